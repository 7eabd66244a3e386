"""The exploration agents by name: one spec grammar (``mbie``, ``mbie-eb:BETA``, ``ucrl2:DELTA``, ...).

:data:`AGENTS` parses a spec into an :class:`Agent`, a frozen description that the drivers turn
into the kernels' :class:`~bellkit.exploration.kernels.Rule`. The same registry serves the API
(``bk.exploration.run(mdp, "mbie-eb:0.5", ...)``), the CLI (``bellkit explore --agents``) and its
messages.
"""

from __future__ import annotations

from dataclasses import dataclass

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
        p1: The first parameter (see :class:`~bellkit.exploration.kernels.Rule`).
        p2: The second parameter.
        episodic_only: Whether the agent needs a horizon (UCBVI).
    """

    name: str
    spec: str
    kind: int
    epsilon: float = 0.0
    p1: float = 0.0
    p2: float = 1.0
    episodic_only: bool = False

    def rule(self, r_max: float, gamma: float, horizon: int, tol: float, max_iter: int) -> k.Rule:
        """The numbers the kernels read, for a model with reward bound ``r_max`` and discount ``gamma``."""
        return k.Rule(self.kind, self.epsilon, self.p1, self.p2, r_max, gamma, horizon, tol, max_iter)


def _agent(name: str, kind: int, **fields: float | bool) -> Agent:
    shown = ":".join(
        f"{v:g}" for key, v in fields.items() if key in ("epsilon", "p1", "p2") and v is not None
    )
    return Agent(name, f"{name}:{shown}" if shown else name, kind, **fields)  # type: ignore[arg-type]


AGENTS = Registry(
    "exploration agent",
    (
        Form(
            "rmax",
            (Param("m", "int", default=16, low=1),),
            lambda m: _agent("rmax", k.RMAX, p1=float(m)),
            note="R-MAX: a pair is known after M visits",
        ),
        Form(
            "mbie",
            (
                Param("delta", default=0.05, low=0.0, high=1.0, low_open=True, high_open=True),
                Param("scale", default=0.1, low=0.0, low_open=True),
            ),
            lambda delta, scale: _agent("mbie", k.MBIE, p1=delta, p2=scale),
            note="MBIE: confidence 1 - DELTA, widths times SCALE",
        ),
        Form(
            "mbie-eb",
            (Param("beta", default=0.1, low=0.0),),
            lambda beta: _agent("mbie-eb", k.MBIE_EB, p1=beta),
            note="bonus BETA r_max / sqrt(n)",
        ),
        Form(
            "ucbvi",
            (
                Param("bonus", "str", default="bernstein", choices=("bernstein", "hoeffding")),
                Param("scale", default=1.0, low=0.0),
            ),
            lambda bonus, scale: Agent(
                "ucbvi",
                f"ucbvi:{bonus}:{scale:g}",
                k.UCBVI,
                p1=float(bonus == "bernstein"),
                p2=scale,
                episodic_only=True,
            ),
            note="episodic; bonus times SCALE",
        ),
        Form(
            "psrl",
            (
                Param("prior", default=1.0, low=0.0, low_open=True),
                Param("epochs", "str", default="doubling", choices=("doubling", "tsde")),
            ),
            lambda prior, epochs: Agent(
                "psrl", f"psrl:{prior:g}:{epochs}", k.PSRL, p1=prior, p2=float(epochs == "tsde")
            ),
            note="Dirichlet(PRIOR) on T; continuing epochs by the doubling rule or TSDE's",
        ),
        Form(
            "ucrl2",
            (Param("delta", default=0.05, low=0.0, high=1.0, low_open=True, high_open=True),),
            lambda delta: _agent("ucrl2", k.UCRL2, p1=delta),
            note="confidence 1 - DELTA",
        ),
        Form(
            "ce",
            (Param("epsilon", default=0.1, low=0.0, high=1.0), Param("laplace", default=1.0, low=0.0)),
            lambda epsilon, laplace: _agent("ce", k.CE, epsilon=epsilon, p1=laplace),
            note="certainty equivalence, epsilon-greedy on the Laplace estimate",
        ),
        Form(
            "q-learning",
            (
                Param("epsilon", default=0.1, low=0.0, high=1.0),
                Param("alpha", default=0.1, low=0.0, high=1.0, low_open=True),
            ),
            lambda epsilon, alpha: _agent("q-learning", k.Q_LEARNING, epsilon=epsilon, p1=alpha),
            note="epsilon-greedy Q-learning with step size ALPHA",
        ),
        Form(
            "optimistic-q",
            (Param("alpha", default=0.1, low=0.0, high=1.0, low_open=True),),
            lambda alpha: _agent("optimistic-q", k.OPTIMISTIC_Q, p1=alpha),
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
