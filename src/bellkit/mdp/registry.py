"""Turn a name on the command line into a model: built-ins, Gymnasium ids, saved files, random MDPs."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np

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


def _sea_side(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 1000:
        raise ValueError(f"expected the side N, an integer in 1..1000, got {text!r}")
    return int(text)


DEEP_SEA = Registry("deep sea", (Form("deep-sea", (Param("N", _sea_side),), lambda n: n),))
"""``deep-sea:N``: ``deep_sea(N)``, bsuite's N x N DeepSea."""

#: Default discount for Gymnasium envs, which carry none of their own.
GYM_DEFAULT_GAMMA = 0.99


@dataclass(frozen=True)
class ModelRecord:
    """Everything bellkit knows about a named model: one record per name, read by every surface.

    The CLI, sweeps, the tour and the explorer read these records (through :func:`resolve`,
    :func:`record` and :data:`MODELS`); adding a model is one entry in :data:`MODELS`.

    Attributes:
        name: The name :func:`resolve` takes (a family's pattern, ``slow-grid:N``, for a family).
        title: One line for menus.
        build: ``(**options) -> FiniteMDP`` for bellkit's own models (``options`` are ``gamma``, the
            slip's keyword arguments and a family's parameters); ``None`` for a Gymnasium id.
        parse: A family's ``name -> options`` (``slow-grid:10`` -> ``{"n": 10}``); ``None`` otherwise.
        layout: How plots and the explorer draw the states: ``"line"``, ``"grid"`` or ``"wrap"``.
        grid: ``options -> (rows, cols)`` for a grid whose shape the model's states do not say.
        marks: ``(model, env) -> one letter per state`` (``A``, ``H``, ``C``, ...) for the explorer;
            ``env`` is the Gymnasium env a model came from, else ``None``.
        arrows: The compass direction of each action, where the action labels do not say it.
        slip: The default probability that a move goes astray; ``None``: the model has no slip.
        slip_options: ``slip -> the builder's (or gymnasium.make's) keyword arguments``.
        menu: The name the explorer's menu lists (a family's instance); ``None``: not listed.
        goal_reward: The only reward is 1 on reaching a goal, so the undiscounted value of a
            policy is its success probability (the CLI reports it).
        explore_steps: The default budget of ``bellkit explore``.
        notes: What the CLI prints under the model's tables (the lecture's errata).
        seeded: The builder draws the model at random and takes ``seed``.
        size: A family's ``options -> (states, actions, stored probabilities, seconds to build)``,
            known before building (the explorer refuses what would not fit).
        horizon: The episode length of an episodic test bed (``options -> H`` for a family);
            ``None``: continuing. ``bellkit explore --agents`` runs episodes of this length.
    """

    name: str
    title: str
    build: Callable[..., FiniteMDP] | None = None
    parse: Callable[[str], dict[str, Any]] | None = None
    layout: Literal["line", "grid", "wrap"] = "wrap"
    grid: Callable[[dict[str, Any]], tuple[int, int]] | None = None
    marks: Callable[[FiniteMDP, Any], list[str]] | None = None
    arrows: tuple[str, ...] | None = None
    slip: float | None = None
    slip_options: Callable[[float], dict[str, Any]] | None = None
    menu: str | None = None
    goal_reward: bool = False
    explore_steps: int = 50_000
    notes: str = ""
    seeded: bool = False
    size: Callable[[dict[str, Any]], tuple[int, int, int, float]] | None = None
    horizon: int | Callable[[dict[str, Any]], int] | None = None


@dataclass(frozen=True)
class NamedMDP:
    """A model together with its record and what loading it found out.

    Attributes:
        mdp: The model.
        name: The name it was loaded by.
        grid: ``(rows, cols)`` when states are cells of a grid (for plots), else ``None``.
        max_episode_steps: The Gymnasium env's time limit, when it came from one.
        record: The model's :class:`ModelRecord` (a plain one for files and other Gymnasium ids).
        marks: One letter per state for the explorer (``""`` for none), from the record.
        horizon: The episode length of an episodic test bed (its record's), else ``None``.
    """

    mdp: FiniteMDP
    name: str
    grid: tuple[int, int] | None = None
    max_episode_steps: int | None = None
    record: ModelRecord | None = None
    marks: tuple[str, ...] | None = None
    horizon: int | None = None


def _gridworld_5x5_marks(mdp: FiniteMDP, env: Any) -> list[str]:
    marks = [""] * mdp.n_states
    for label, mark in (((0, 1), "A"), ((0, 3), "B"), ((4, 1), "A'"), ((2, 3), "B'")):
        marks[mdp.state_index(label)] = mark
    return marks


def _terminal_marks(mdp: FiniteMDP, env: Any) -> list[str]:
    return ["end" if t else "" for t in mdp.terminal]


def _lake_marks(mdp: FiniteMDP, env: Any) -> list[str]:
    """Gymnasium's map letters: S(tart), F(rozen), H(ole), G(oal)."""
    return [ch.decode() for ch in np.asarray(env.unwrapped.desc).ravel()]


def _cliff_marks(mdp: FiniteMDP, env: Any) -> list[str]:
    """C on the cliff (the cells no move ever enters: a step there goes back to the start), S, G."""
    entered = np.asarray(mdp.successor_graph().sum(axis=0)).ravel() > 0
    start = int(np.argmax(mdp.initial))
    marks = ["C" if not entered[s] and s != start else "" for s in range(mdp.n_states)]
    marks[start] = "S"
    return _goal_marks(mdp, marks)


def _goal_marks(mdp: FiniteMDP, marks: list[str]) -> list[str]:
    for s in np.flatnonzero(mdp.terminal):
        marks[int(s)] = marks[int(s)] or "G"
    return marks


def _lake_slip(slip: float) -> dict[str, Any]:
    return {"is_slippery": slip > 0, "success_rate": 1.0 - slip}  # FrozenLake: astray = sideways


def _grid_slip(slip: float) -> dict[str, Any]:
    check_number("slip", slip, low=0.0, high=1.0, high_open=True)
    return {"success": 1.0 - slip}


def _random_size(options: dict[str, Any]) -> tuple[int, int, int, float]:
    S, A, K = options["dims"]
    # many successors are the first K of a permutation of all S states, drawn per pair
    return S, A, S * A * K, 1e-7 * S * A * K + (5e-8 * S * A * S if K * K > S else 0.0)


def _random(dims: tuple[int, int, int], gamma: float = 0.9, seed: Seed = None) -> FiniteMDP:
    return examples.random_mdp(*dims, seed=seed, gamma=gamma)


def _lake(name: str, title: str) -> ModelRecord:
    """A Gymnasium frozen lake: its map's letters, a slip of 2/3 (sideways), reward 1 at the goal."""
    return ModelRecord(
        name,
        title,
        layout="grid",
        marks=_lake_marks,
        slip=2 / 3,
        slip_options=_lake_slip,
        menu=name,
        goal_reward=True,
    )


_ROBOT_ERRATA = (
    "Lecture notes errata (see docs/lecture-errata.md): the notes label the t = 2 iterate Q^2 "
    "again (it is Q^3); their Q_right^2 has 8 entries for 7 states (an extra 0); they print "
    "Q_right(3) as 470.72 where the value is 470.7259..., i.e. 470.73; and pi* lists 6 "
    "actions for 7 states (right in -1..4, left in 5)."
)

#: Every named model, in the explorer's menu order.
MODELS: tuple[ModelRecord, ...] = (
    ModelRecord(
        "robot-line",
        "The lecture's robot on a line: 7 states, R(0, left) = 1, R(4, right) = 100",
        examples.robot_line,
        layout="line",
        marks=lambda mdp, env: ["start" if x == 0 else "" for x in mdp.states],
        slip=0.01,
        slip_options=lambda slip: {"slip": slip},
        menu="robot-line",
        explore_steps=5_000,
        notes=_ROBOT_ERRATA,
    ),
    ModelRecord(
        "gridworld-5x5",
        "Sutton & Barto, Example 3.5: the 5x5 grid with A and B",
        examples.gridworld_5x5,
        layout="grid",
        grid=lambda _: (5, 5),
        marks=_gridworld_5x5_marks,
        menu="gridworld-5x5",
    ),
    ModelRecord(
        "gridworld-4x4",
        "Sutton & Barto, Example 4.1: the 4x4 grid with terminal corners",
        examples.gridworld_4x4,
        layout="grid",
        grid=lambda _: (4, 4),
        marks=_terminal_marks,
        menu="gridworld-4x4",
    ),
    ModelRecord(
        "gambler",
        "Sutton & Barto, Example 4.3: the gambler's problem (p = 0.4)",
        examples.gambler,
        menu="gambler",
    ),
    ModelRecord("car-rental", "Sutton & Barto, Example 4.2: Jack's car rental", examples.car_rental),
    _lake("FrozenLake-v1", "Gymnasium's 4x4 frozen lake (slippery)"),
    _lake("FrozenLake8x8-v1", "Gymnasium's 8x8 frozen lake (slippery)"),
    ModelRecord(
        "CliffWalking-v1",
        "Gymnasium's cliff walk (Sutton & Barto, Example 6.6)",
        layout="grid",
        marks=_cliff_marks,
        menu="CliffWalking-v1",
    ),
    ModelRecord(
        "slow-grid:N",
        "A {n}x{n} grid that mixes slowly (gamma near 1)",
        examples.slow_grid,
        parse=lambda name: {"n": SLOW_GRID.parse(name)},
        size=lambda o: (o["n"] ** 2, 4, 8 * o["n"] ** 2, 4e-7 * o["n"] ** 2),
        layout="grid",
        grid=lambda options: (options["n"], options["n"]),
        arrows=("N", "S", "W", "E"),
        slip=0.1,
        slip_options=_grid_slip,
        menu="slow-grid:10",
    ),
    ModelRecord(
        "mdptoolbox-small",
        "pymdptoolbox's two-state example",
        examples.mdptoolbox_small,
        menu="mdptoolbox-small",
    ),
    ModelRecord("Taxi-v4", "Gymnasium's taxi (500 states)", menu="Taxi-v4"),
    ModelRecord(
        "riverswim",
        "Strehl & Littman's RiverSwim: 6 states, 10,000 at the far end against the current",
        examples.riverswim,
        layout="line",
        menu="riverswim",
        explore_steps=5_000,
        notes="Strehl & Littman (2008): the env pays 5 on (0, left, 0) and 10,000 on (5, right, 5); "
        "R is their expectation (R[5, right] = 3000). Start 0.5/0.5 over states 1 and 2.",
    ),
    ModelRecord(
        "riverswim-osband",
        "Osband et al.'s RiverSwim (PSRL, 2013): episodic, horizon 20, start at 0",
        lambda gamma=0.95: examples.riverswim("osband", gamma=gamma),
        layout="line",
        menu="riverswim-osband",
        explore_steps=200_000,
        horizon=examples.RIVERSWIM_OSBAND_HORIZON,
    ),
    ModelRecord(
        "six-arms",
        "Strehl & Littman's SixArms: a hub and six arms paying 50 .. 6000",
        examples.six_arms,
        menu="six-arms",
        explore_steps=5_000,
    ),
    ModelRecord(
        "deep-sea:N",
        "bsuite's DeepSea: an {n}x{n} staircase, 1 for always going right",
        lambda n, gamma=1.0: examples.deep_sea(n).replace(gamma=gamma),
        parse=lambda name: {"n": DEEP_SEA.parse(name)},
        size=lambda o: (o["n"] ** 2 + 1, 2, 2 * o["n"] ** 2 + 2, 2e-6 * o["n"] ** 2),
        marks=lambda mdp, env: [""] * (mdp.n_states - 1) + ["end"],
        menu="deep-sea:10",
        horizon=lambda o: int(o["n"]),
    ),
    ModelRecord(
        "random:SxAxK",
        "A random MDP: S states, A actions, K successors per pair",
        _random,
        parse=lambda name: {"dims": RANDOM.parse(name)},
        seeded=True,
        size=_random_size,
    ),
)


def record(name: str) -> ModelRecord | None:
    """The record of the model ``name`` (a family's for its instances), else ``None``.

    Files and the Gymnasium ids without an entry in :data:`MODELS` have no record.
    """
    for rec in MODELS:
        if rec.name == name or (rec.parse is not None and name.split(":")[0] == rec.name.split(":")[0]):
            return rec
    return None


def title(name: str) -> str:
    """The menu line of the model ``name`` (a family's filled in: ``A 10x10 grid ...``), else ``name``."""
    rec = record(name)
    if rec is None:
        return name
    try:
        return rec.title.format(**(rec.parse(name) if rec.parse is not None else {}))
    except ValueError:
        return rec.title


def known_names() -> list[str]:
    """Names ``resolve`` accepts besides Gymnasium ids and files (bellkit's own models)."""
    return [rec.name for rec in MODELS if rec.build is not None]


#: The models with a slip probability (a move that goes astray) and its default.
SLIP_DEFAULTS: dict[str, float] = {rec.name: rec.slip for rec in MODELS if rec.slip is not None}


def slip_default(spec: str) -> float | None:
    """The default slip probability of the model ``spec``, or ``None`` when it has none."""
    rec = record(spec)
    return rec.slip if rec is not None else None


def _slip_options(rec: ModelRecord | None, spec: str, slip: float | None) -> dict[str, Any]:
    """The model's own keyword arguments for ``slip`` (the probability that a move goes astray)."""
    if slip is None:
        return {}
    if rec is None or rec.slip_options is None:
        raise ValueError(f"{spec} has no slip probability; models with one: {', '.join(SLIP_DEFAULTS)}")
    return rec.slip_options(check_number("slip", slip, low=0.0, high=1.0))


def resolve(
    spec: str, gamma: float | None = None, seed: Seed = None, slip: float | None = None, **gym_kwargs: Any
) -> NamedMDP:
    """Load a model by name.

    Args:
        spec: A built-in name (``robot-line``, ``gridworld-5x5``, ``gridworld-4x4``, ``gambler``,
            ``car-rental``, ``mdptoolbox-small``, ``riverswim``, ``riverswim-osband``,
            ``six-arms``), ``random:SxAxK`` (``random_mdp(S, A, K)``), ``slow-grid:N``
            (``slow_grid(N)``), ``deep-sea:N`` (``deep_sea(N)``), a saved ``.npz`` file,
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
    rec = record(spec)
    model_kwargs = _slip_options(rec, spec, slip)
    if rec is not None and rec.build is not None:
        options = rec.parse(spec) if rec.parse is not None else {}
        extra = {"seed": seed} if rec.seeded else {}
        mdp = rec.build(**options, **extra, **model_kwargs, **({} if gamma is None else {"gamma": gamma}))
        grid = rec.grid(options) if rec.grid is not None else None
        named = _named(mdp, spec, rec, grid, None, None)
        horizon = rec.horizon(options) if callable(rec.horizon) else rec.horizon
        return named if horizon is None else replace(named, horizon=horizon)
    if spec.endswith(".npz"):
        from bellkit._files import check_input

        mdp = FiniteMDP.load(check_input(spec, "model file"))
        return NamedMDP(mdp if gamma is None else mdp.replace(gamma=gamma), spec)
    if re.match(r"^[\w/.:-]+-v\d+$", spec):
        clash = sorted(set(model_kwargs) & set(gym_kwargs))
        if clash:
            raise ValueError(f"give slip or the gymnasium option(s) {', '.join(clash)}, not both")
        gamma = GYM_DEFAULT_GAMMA if gamma is None else gamma
        return _from_gym(spec, rec, gamma, {**gym_kwargs, **model_kwargs})
    raise ValueError(
        f"unknown MDP {spec!r}; known: {', '.join(known_names())}, a saved .npz file, "
        "or a Gymnasium toy-text id (FrozenLake-v1, CliffWalking-v1, Taxi-v4)"
    )


def _named(
    mdp: FiniteMDP,
    name: str,
    rec: ModelRecord | None,
    grid: tuple[int, int] | None,
    limit: int | None,
    env: Any,
) -> NamedMDP:
    marks = None
    if rec is not None and rec.marks is not None:
        marks = tuple(rec.marks(mdp, env))
    if grid is not None and mdp.grid is None:
        mdp = mdp.replace(grid=grid)  # the model carries its grid, so its views draw it
    return NamedMDP(mdp, name, grid, limit, rec, marks)


def _from_gym(env_id: str, rec: ModelRecord | None, gamma: float, gym_kwargs: dict[str, Any]) -> NamedMDP:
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
    return _named(FiniteMDP.from_gymnasium(env, gamma), env_id, rec, grid, limit, env)
