"""The exploration agents by name: one spec grammar (``mbie``, ``mbie-eb:BETA``, ``ucrl2:DELTA``, ...).

:data:`AGENTS` parses a spec into an :class:`Agent`, a frozen description that the drivers turn
into the kernels' :class:`~bellkit.exploration.kernels.Rule`. The same registry serves the API
(``bk.exploration.run(mdp, "mbie-eb:0.5", ...)``), the CLI (``bellkit explore --agents``) and its
messages.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from bellkit.exploration import kernels as k
from bellkit.specs import Form, Param, Registry

__all__ = ["AGENTS", "Agent", "parse_agent"]


@dataclass(frozen=True)
class Agent:
    """One exploration agent, as its spec names it.

    Attributes:
        name: The spec's head (``mbie-eb``).
        spec: The spec as given, normalised (``mbie-eb:0.5``).
        kind: The kernels' agent code.
        epsilon: Probability of a random action (``ce``, ``q-learning``).
        params: The agent's own parameters by their :class:`~bellkit.exploration.kernels.Rule`
            field names (``(("delta", 0.05), ("scale", 0.1))`` for MBIE).
        episodic_only: Whether the agent needs a horizon (UCBVI).
    """

    name: str
    spec: str
    kind: int
    epsilon: float = 0.0
    params: tuple[tuple[str, float | bool], ...] = ()
    episodic_only: bool = False

    def rule(self, r_max: float, gamma: float, horizon: int, tol: float, max_iter: int) -> k.Rule:
        """The numbers the kernels read, for a model with reward bound ``r_max`` and discount ``gamma``."""
        named: dict[str, Any] = dict(self.params)
        return k.Rule(self.kind, self.epsilon, r_max, gamma, horizon, tol, max_iter, **named)


def _agent(name: str, kind: int, epsilon: float | None = None, **params: float) -> Agent:
    """An agent whose spec lists its values in order (``mbie:0.05:0.1``)."""
    shown = ":".join(f"{v:g}" for v in ([epsilon] if epsilon is not None else []) + list(params.values()))
    return Agent(name, f"{name}:{shown}" if shown else name, kind, epsilon or 0.0, tuple(params.items()))


AGENTS = Registry(
    "exploration agent",
    (
        Form(
            "rmax",
            (Param("m", "int", default=16, low=1),),
            lambda m: _agent("rmax", k.RMAX, m=float(m)),
            note="R-MAX: a pair is known after M visits",
        ),
        Form(
            "mbie",
            (
                Param("delta", default=0.05, low=0.0, high=1.0, low_open=True, high_open=True),
                Param("scale", default=0.1, low=0.0, low_open=True),
            ),
            lambda delta, scale: _agent("mbie", k.MBIE, delta=delta, scale=scale),
            note="MBIE: confidence 1 - DELTA, widths times SCALE",
        ),
        Form(
            "mbie-eb",
            (Param("beta", default=0.1, low=0.0),),
            lambda beta: _agent("mbie-eb", k.MBIE_EB, beta=beta),
            note="bonus BETA r_max / sqrt(n)",
        ),
        Form(
            "ucbvi",
            (
                Param("bonus", "str", default="bernstein", choices=("bernstein", "hoeffding")),
                Param("scale", default=1.0, low=0.0),
                Param("delta", default=0.1, low=0.0, high=1.0, low_open=True, high_open=True),
            ),
            lambda bonus, scale, delta: Agent(
                "ucbvi",
                f"ucbvi:{bonus}:{scale:g}" + ("" if delta == 0.1 else f":{delta:g}"),
                k.UCBVI,
                params=(("bernstein", bonus == "bernstein"), ("scale", scale), ("delta", delta)),
                episodic_only=True,
            ),
            note="episodic; bonus times SCALE, confidence 1 - DELTA",
        ),
        Form(
            "psrl",
            (
                Param("prior", default=1.0, low=0.0, low_open=True),
                Param("epochs", "str", default="doubling", choices=("doubling", "tsde")),
            ),
            lambda prior, epochs: Agent(
                "psrl",
                f"psrl:{prior:g}:{epochs}",
                k.PSRL,
                params=(("prior", prior), ("tsde", epochs == "tsde")),
            ),
            note="Dirichlet(PRIOR) on T; continuing epochs by the doubling rule or TSDE's",
        ),
        Form(
            "ucrl2",
            (Param("delta", default=0.05, low=0.0, high=1.0, low_open=True, high_open=True),),
            lambda delta: _agent("ucrl2", k.UCRL2, delta=delta),
            note="confidence 1 - DELTA",
        ),
        Form(
            "ce",
            (Param("epsilon", default=0.1, low=0.0, high=1.0), Param("laplace", default=1.0, low=0.0)),
            lambda epsilon, laplace: _agent("ce", k.CE, epsilon=epsilon, laplace=laplace),
            note="certainty equivalence, epsilon-greedy on the Laplace estimate",
        ),
        Form(
            "q-learning",
            (
                Param("epsilon", default=0.1, low=0.0, high=1.0),
                Param("alpha", default=0.1, low=0.0, high=1.0, low_open=True),
            ),
            lambda epsilon, alpha: _agent("q-learning", k.Q_LEARNING, epsilon=epsilon, alpha=alpha),
            note="epsilon-greedy Q-learning with step size ALPHA",
        ),
        Form(
            "optimistic-q",
            (Param("alpha", default=0.1, low=0.0, high=1.0, low_open=True),),
            lambda alpha: _agent("optimistic-q", k.OPTIMISTIC_Q, alpha=alpha),
            note="greedy Q-learning from Q = r_max / (1 - gamma)",
        ),
    ),
)


def parse_agent(spec: str | Agent) -> Agent:
    """An :class:`Agent` from its spec (an :class:`Agent` is returned as it is).

    Raises:
        ValueError: Naming the spec and the allowed forms.
    """
    if isinstance(spec, Agent):
        return spec
    agent: Agent = AGENTS.parse(spec)
    return agent
