"""Turn a name on the command line into a model: built-ins, Gymnasium ids, saved files, random MDPs."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bellkit._types import Seed
from bellkit.mdp import examples
from bellkit.mdp.model import FiniteMDP
from bellkit.specs import Form, Param, Registry, check_number


def _dims(text: str) -> tuple[int, int, int]:
    parts = text.split("x")
    if len(parts) != 3 or not all(p.isdigit() for p in parts):
        raise ValueError(f"expected SxAxK (three positive integers joined by x), got {text!r}")
    S, A, K = (int(p) for p in parts)
    if min(S, A, K) < 1 or K > S:
        raise ValueError(f"need S, A, K >= 1 and K <= S, got {text!r}")
    return S, A, K


RANDOM = Registry("random model", (Form("random", (Param("SxAxK", _dims),), lambda dims: dims),))
"""``random:SxAxK``: ``random_mdp(S, A, K)`` (S states, A actions, K successors per pair)."""


def _side(text: str) -> int:
    if not text.isdigit() or int(text) < 2:
        raise ValueError(f"expected the grid side N, an integer >= 2, got {text!r}")
    return int(text)


SLOW_GRID = Registry("slow grid", (Form("slow-grid", (Param("N", _side),), lambda n: n),))
"""``slow-grid:N``: ``slow_grid(N)``, the N x N grid that mixes slowly (gamma near 1)."""

#: Default discount for Gymnasium envs, which carry none of their own.
GYM_DEFAULT_GAMMA = 0.99


@dataclass(frozen=True)
class NamedMDP:
    """A model together with what the command line knows about its layout.

    Attributes:
        mdp: The model.
        name: The name it was loaded by.
        grid: ``(rows, cols)`` when states are cells of a grid (for plots), else ``None``.
        max_episode_steps: The Gymnasium env's time limit, when it came from one.
    """

    mdp: FiniteMDP
    name: str
    grid: tuple[int, int] | None = None
    max_episode_steps: int | None = None


def known_names() -> list[str]:
    """Names ``resolve`` accepts besides Gymnasium ids and files."""
    return [*examples.BUILTIN, "random:SxAxK", "slow-grid:N"]


#: The models with a slip probability (a move that goes astray) and its default.
SLIP_DEFAULTS: dict[str, float] = {
    "robot-line": 0.01,
    "slow-grid:N": 0.1,
    "FrozenLake-v1": 2 / 3,
    "FrozenLake8x8-v1": 2 / 3,
}


def slip_default(spec: str) -> float | None:
    """The default slip probability of the model ``spec``, or ``None`` when it has none."""
    return SLIP_DEFAULTS.get("slow-grid:N" if spec.startswith("slow-grid") else spec)


def _slip_options(spec: str, slip: float | None) -> dict[str, Any]:
    """The model's own keyword arguments for ``slip`` (the probability that a move goes astray)."""
    if slip is None:
        return {}
    if slip_default(spec) is None:
        raise ValueError(f"{spec} has no slip probability; models with one: {', '.join(SLIP_DEFAULTS)}")
    slip = check_number("slip", slip, low=0.0, high=1.0)
    if spec == "robot-line":
        return {"slip": slip}
    if spec.startswith("slow-grid"):
        check_number("slip", slip, low=0.0, high=1.0, high_open=True)
        return {"success": 1.0 - slip}
    return {"is_slippery": slip > 0, "success_rate": 1.0 - slip}  # FrozenLake: astray = sideways


def resolve(
    spec: str, gamma: float | None = None, seed: Seed = None, slip: float | None = None, **gym_kwargs: Any
) -> NamedMDP:
    """Load a model by name.

    Args:
        spec: A built-in name (``robot-line``, ``gridworld-5x5``, ``gridworld-4x4``, ``gambler``,
            ``car-rental``, ``mdptoolbox-small``), ``random:SxAxK`` (``random_mdp(S, A, K)``),
            ``slow-grid:N`` (``slow_grid(N)``), a saved ``.npz`` file,
            or a Gymnasium toy-text id such as ``FrozenLake-v1``.
        gamma: Discount; ``None`` keeps the model's own (0.99 for Gymnasium envs).
        seed: Seed for ``random:`` models.
        slip: Probability that a move goes astray, for the models that have one
            (:data:`SLIP_DEFAULTS`): the robot's reversed command, the slow grid's failed move,
            FrozenLake's sideways slide (``success_rate = 1 - slip``); ``None`` keeps the default.
        **gym_kwargs: Passed to ``gymnasium.make`` for Gymnasium ids.

    Raises:
        ValueError: If the name is unknown (the message lists the known names), or for a slip
            out of ``[0, 1]`` or given to a model without one.
    """
    model_kwargs = _slip_options(spec, slip)
    if spec in examples.BUILTIN:
        kwargs = model_kwargs if gamma is None else {"gamma": gamma, **model_kwargs}
        mdp = examples.BUILTIN[spec](**kwargs)
        grid = {"gridworld-5x5": (5, 5), "gridworld-4x4": (4, 4)}.get(spec)
        return NamedMDP(mdp, spec, grid)
    if spec.startswith("random:") or spec == "random":
        S, A, K = RANDOM.parse(spec)
        mdp = examples.random_mdp(S, A, K, seed=seed, gamma=0.9 if gamma is None else gamma)
        return NamedMDP(mdp, spec)
    if spec.startswith("slow-grid"):
        n = SLOW_GRID.parse(spec)
        mdp = examples.slow_grid(n, **({} if gamma is None else {"gamma": gamma}), **model_kwargs)
        return NamedMDP(mdp, spec, (n, n))
    if spec.endswith(".npz"):
        if not Path(spec).exists():
            raise FileNotFoundError(f"no such model file: {spec}")
        mdp = FiniteMDP.load(spec)
        return NamedMDP(mdp if gamma is None else mdp.replace(gamma=gamma), spec)
    if re.match(r"^[\w/.:-]+-v\d+$", spec):
        clash = sorted(set(model_kwargs) & set(gym_kwargs))
        if clash:
            raise ValueError(f"give slip or the gymnasium option(s) {', '.join(clash)}, not both")
        return _from_gym(spec, GYM_DEFAULT_GAMMA if gamma is None else gamma, {**gym_kwargs, **model_kwargs})
    raise ValueError(
        f"unknown MDP {spec!r}; known: {', '.join(known_names())}, a saved .npz file, "
        "or a Gymnasium toy-text id (FrozenLake-v1, CliffWalking-v1, Taxi-v4)"
    )


def _from_gym(env_id: str, gamma: float, gym_kwargs: dict[str, Any]) -> NamedMDP:
    from bellkit.gym_make import make_env

    env = make_env(env_id, **gym_kwargs)
    base = env.unwrapped
    grid = None
    desc = getattr(base, "desc", None)
    if desc is not None and getattr(desc, "ndim", 0) == 2 and type(base).__name__ == "FrozenLakeEnv":
        grid = (int(desc.shape[0]), int(desc.shape[1]))
    elif isinstance(shape := getattr(base, "shape", None), tuple) and len(shape) == 2:
        grid = (int(shape[0]), int(shape[1]))
    limit = env.spec.max_episode_steps if env.spec is not None else None
    return NamedMDP(FiniteMDP.from_gymnasium(env, gamma), env_id, grid, limit)
