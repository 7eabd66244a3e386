"""The benchmark POMDPs of the point-based literature, built from their definitions.

* :func:`rock_sample` -- RockSample (Smith and Simmons 2004), as named instances of ZMDP's
  generators (trey0/zmdp, ``src/pomdpModels/gen_RockSample_*``): their rock positions, start
  cells and sensors, which differ between instances (:data:`ROCK_SAMPLES`);
* :func:`tag` -- Tag (Pineau, Gordon and Thrun 2003), as APPL ships it (SARSOP's
  ``examples/POMDP/TagAvoid.pomdp``);
* :func:`four_by_three` -- Russell and Norvig's 4x3 maze with Parr and Russell's wall detectors
  (pomdp-solve's ``4x3.95.POMDP``).

No file is read: the collections are under other licences. The tests pin each builder to its
definition, and ``benchmarks/pomdp_models.py`` compares it entry by entry with the fetched file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from bellkit._memory import require_memory
from bellkit.pomdp.model import FinitePOMDP
from bellkit.specs import check_count, check_number

__all__ = ["ROCK_SAMPLES", "RockSampleLayout", "four_by_three", "rock_sample", "tag"]


@dataclass(frozen=True)
class RockSampleLayout:
    """One RockSample instance: an ``n x n`` grid, the rocks, the start cell and the sensor.

    Cells are ``(x, y)``, ``x`` growing east and ``y`` north. Checking rock ``i`` from distance
    ``d`` reads its true quality with probability ``(1 + eta) / 2``, the efficiency
    ``eta = 2^(-d / half_distance)`` (ZMDP's 4x4 instance uses ``eta = exp(-d)``, that is
    ``half_distance = ln 2``).
    """

    n: int
    rocks: tuple[tuple[int, int], ...]
    start: tuple[int, int]
    half_distance: float
    source: str

    def __post_init__(self) -> None:
        check_count("n", self.n)
        if not self.rocks:
            raise ValueError("a RockSample needs at least one rock, got none")
        for what, cells in (("rock", self.rocks), ("start", (self.start,))):
            for cell in cells:
                if not (
                    len(cell) == 2
                    and all(isinstance(c, (int, np.integer)) and not isinstance(c, bool) for c in cell)
                    and all(0 <= int(c) < self.n for c in cell)
                ):
                    raise ValueError(f"{what} cell {cell!r} is not (x, y) with integers in 0..{self.n - 1}")
        if len(set(map(tuple, self.rocks))) < len(self.rocks):
            raise ValueError(f"two rocks share a cell: {self.rocks!r}")
        check_number("half_distance", self.half_distance, low=0.0, low_open=True, finite=True)

    @property
    def n_states(self) -> int:
        """``n^2 2^k`` positions and rock qualities, and the terminal state."""
        return int(self.n * self.n * 2 ** len(self.rocks) + 1)


ROCK_SAMPLES: dict[str, RockSampleLayout] = {
    "zmdp-4-4": RockSampleLayout(
        4, ((3, 1), (2, 1), (1, 3), (1, 0)), (0, 2), math.log(2.0), "gen_RockSample_4_4 (eta = exp(-d))"
    ),
    "zmdp-5-5": RockSampleLayout(
        5, ((2, 4), (0, 4), (3, 3), (2, 2), (4, 1)), (0, 2), 4.0, "gen_RockSample_5_5"
    ),
    "zmdp-5-7": RockSampleLayout(
        5, ((1, 0), (2, 1), (1, 2), (2, 2), (4, 2), (0, 3), (3, 4)), (0, 2), 20.0, "gen_RockSample_5_7"
    ),
    "zmdp-7-8": RockSampleLayout(
        7,
        ((2, 0), (0, 1), (3, 1), (6, 3), (2, 4), (3, 4), (5, 5), (1, 6)),
        (0, 3),
        20.0,
        "gen_RockSample_7_8",
    ),
    "zmdp-10-10": RockSampleLayout(
        10,
        ((0, 3), (0, 7), (1, 8), (3, 3), (3, 8), (4, 3), (5, 8), (6, 1), (9, 3), (9, 9)),
        (0, 5),
        20.0,
        "gen_RockSample_10_10",
    ),
}
"""ZMDP's RockSample(n, k) instances, by name (``rock_sample("zmdp-7-8")``)."""

_GOOD, _BAD = 0, 1
_MOVES = ((0, 1), (1, 0), (0, -1), (-1, 0))  # north, east, south, west


def rock_sample(
    name: str | RockSampleLayout = "zmdp-4-4",
    gamma: float = 0.95,
    exit_reward: float = 10.0,
    sample_reward: float = 10.0,
    illegal_reward: float = -100.0,
) -> FinitePOMDP:
    """RockSample (Smith and Simmons 2004): a rover samples rocks of unknown quality, then leaves east.

    The rover knows its cell; each rock is good or bad, uniformly and independently at the start.
    Moving off the east edge ends the episode with ``exit_reward``; sampling the rock under the
    rover pays ``sample_reward`` if it is good (it becomes bad) and ``-sample_reward`` if not;
    checking rock ``i`` leaves everything as it is and observes ``good`` or ``bad`` through the
    distance-dependent sensor. As ZMDP's generators write it, moving into another edge or
    sampling where no rock lies ends the episode with ``illegal_reward``. The terminal state
    absorbs with reward 0; every observation but a check's is ``good``.

    States are ``r + 2^k (y + n x)`` (``r`` the rocks' qualities, rock ``i`` good when bit
    ``k - 1 - i`` is set), the terminal state last; actions are ``north, east, south, west,
    check-0 .. check-(k-1), sample``: the generators' numbering, so that a policy or a value
    transfers between their files and this model.

    Args:
        name: A key of :data:`ROCK_SAMPLES` (``zmdp-4-4``, ``zmdp-5-5``, ``zmdp-5-7``,
            ``zmdp-7-8``, ``zmdp-10-10``) or a :class:`RockSampleLayout`.
        gamma: Discount (0.95 in the generators).
        exit_reward: Reward for leaving east.
        sample_reward: Reward for sampling a good rock (its negative for a bad one).
        illegal_reward: Reward for a move into another edge or a sample off a rock.

    Raises:
        ValueError: For an unknown name (listing the known ones).
    """
    if isinstance(name, RockSampleLayout):
        layout = name
    elif name in ROCK_SAMPLES:
        layout = ROCK_SAMPLES[name]
    else:
        raise ValueError(f"unknown RockSample {name!r}; known: {', '.join(ROCK_SAMPLES)}")
    n, k = layout.n, len(layout.rocks)
    R_count = 2**k
    S = layout.n_states
    end = S - 1
    A = 4 + k + 1
    # Z dense (A, S, 2), T one entry a row, the build's index arrays: refused before any is made
    require_memory(S * A * (2 * 8 + 8 + 8 + 8 + 8), f"RockSample of {S:,} states and {A} actions")
    x, y, r = (a.ravel() for a in np.meshgrid(np.arange(n), np.arange(n), np.arange(R_count), indexing="ij"))
    here = r + R_count * (y + n * x)  # each non-terminal state's index, in order: here == arange
    succ = np.empty((S, A), dtype=np.int64)
    rew = np.zeros((S, A))
    for a, (dx, dy) in enumerate(_MOVES):
        xp, yp = x + dx, y + dy
        inside = (xp >= 0) & (xp < n) & (yp >= 0) & (yp < n)
        succ[here, a] = np.where(inside, r + R_count * (yp + n * np.clip(xp, 0, n - 1)), end)
        rew[here, a] = np.where(xp >= n, exit_reward, np.where(inside, 0.0, illegal_reward))
    rock_at = np.full((n, n), -1)
    for i, (rx, ry) in enumerate(layout.rocks):
        rock_at[rx, ry] = i
    rock = rock_at[x, y]
    mask = np.where(rock >= 0, 1 << (k - 1 - np.maximum(rock, 0)), 0)
    good = (r & mask) != 0
    succ[here, 4 + k] = np.where(rock >= 0, here - np.where(good, mask, 0), end)
    rew[here, 4 + k] = np.where(rock < 0, illegal_reward, np.where(good, sample_reward, -sample_reward))
    succ[here, 4 : 4 + k] = here[:, None]  # checking moves nothing
    succ[end] = end
    T = sp.csr_array((np.ones(S * A), succ.ravel(), np.arange(S * A + 1)), shape=(S * A, S))
    Z = np.zeros((A, S, 2))
    Z[:, :, _GOOD] = 1.0
    for i, (rx, ry) in enumerate(layout.rocks):
        eta = 2.0 ** (-np.hypot(x - rx, y - ry) / layout.half_distance)
        rock_good = (r & (1 << (k - 1 - i))) != 0
        p_good = np.where(rock_good, eta, 0.0) + (1.0 - eta) * 0.5
        Z[4 + i, here, _GOOD] = p_good
        Z[4 + i, here, _BAD] = 1.0 - p_good
    initial = np.zeros(S)
    sx, sy = layout.start
    initial[np.arange(R_count) + R_count * (sy + n * sx)] = 1.0 / R_count
    return FinitePOMDP(
        T, Z, rew, gamma, initial,
        actions=("north", "east", "south", "west", *(f"check-{i}" for i in range(k)), "sample"),
        observations=("good", "bad"),
    )  # fmt: skip


# Tag's 29 cells: two rows of ten, and three rows of three above columns 5..7.
_TAG_CELLS = tuple((c % 10, c // 10) for c in range(20)) + tuple((5 + c % 3, 2 + c // 3) for c in range(9))


def tag(gamma: float = 0.95, stay: float = 0.2) -> FinitePOMDP:
    """Tag (Pineau, Gordon and Thrun 2003): a robot chases an opponent it sees only in its own cell.

    Robot and opponent start in independent uniform cells of the 29; the robot knows its own. A
    move costs 1 and is blocked by the walls; ``catch`` in the opponent's cell pays 10 and ends
    the chase (an absorbing *tagged* state, where ``catch`` pays 0), elsewhere it costs 10 and
    nothing moves. While the robot moves, the opponent stays with probability ``stay`` and
    otherwise steps away from the robot's current cell: half of the rest along ``x``, half along
    ``y`` (split between both directions of an axis the two share), a blocked step meaning it
    stays. The observation is the robot's new cell, or ``yes`` where the opponent is in it.

    This is Tag as APPL writes it (SARSOP's ``TagAvoid.pomdp``): states ``30 robot + opponent``
    (opponent 29 is *tagged*), actions ``north, south, east, west, catch``, observations
    ``o0 .. o28, yes``.

    Args:
        gamma: Discount (0.95).
        stay: The opponent's probability of staying while the robot moves, in ``[0, 1]``.
    """
    stay = check_number("stay", stay, low=0.0, high=1.0)
    C = len(_TAG_CELLS)
    at = {cell: i for i, cell in enumerate(_TAG_CELLS)}
    tagged = C
    S, A = C * (C + 1), 5
    moves = ((0, 1), (0, -1), (1, 0), (-1, 0))  # north, south, east, west
    T = sp.lil_array((S * A, S))
    R = np.zeros((S, A))
    Z = np.zeros((A, S, C + 1))

    def step(cell: int, d: tuple[int, int]) -> int:
        x, y = _TAG_CELLS[cell]
        return at.get((x + d[0], y + d[1]), cell)

    for robot in range(C):
        rx, ry = _TAG_CELLS[robot]
        for opp in range(C + 1):
            s = robot * (C + 1) + opp
            R[s, :4] = -1.0
            if opp == tagged:
                for a in range(A):
                    T[s * A + a, s] = 1.0
                continue
            R[s, 4] = 10.0 if opp == robot else -10.0
            T[s * A + 4, robot * (C + 1) + (tagged if opp == robot else opp)] = 1.0
            ox, oy = _TAG_CELLS[opp]
            away: dict[int, float] = {opp: stay}
            share = (1.0 - stay) / 2
            for axis, (mine, theirs) in enumerate(((rx, ox), (ry, oy))):
                signs = (1, -1) if mine == theirs else ((1,) if theirs > mine else (-1,))
                for sign in signs:
                    d = (sign, 0) if axis == 0 else (0, sign)
                    nxt = step(opp, d)
                    away[nxt] = away.get(nxt, 0.0) + share / len(signs)
            for a, d in enumerate(moves):
                robot2 = step(robot, d)
                for opp2, p in away.items():
                    T[s * A + a, robot2 * (C + 1) + opp2] += p
    for robot in range(C):
        for opp in range(C + 1):
            s = robot * (C + 1) + opp
            Z[:, s, robot] = 1.0
            if opp == robot:
                Z[:4, s, robot], Z[:4, s, C] = 0.0, 1.0
    initial = np.zeros(S)
    for robot in range(C):
        initial[robot * (C + 1) : robot * (C + 1) + C] = 1.0 / (C * C)
    return FinitePOMDP(
        sp.csr_array(T), Z, R, gamma, initial,
        actions=("north", "south", "east", "west", "catch"),
        observations=(*(f"o{i}" for i in range(C)), "yes"),
    )  # fmt: skip


def four_by_three(gamma: float = 0.95, step_reward: float = -0.04) -> FinitePOMDP:
    """Russell and Norvig's 4x3 maze, seen through two wall detectors (Parr and Russell 1995).

    Eleven cells around one obstacle; ``+1`` in the top-right cell, ``-1`` below it, and
    ``step_reward`` in the others, paid for the cell acted in. A move goes where meant with
    probability 0.8 and to either side with 0.1 each; a wall or the obstacle leaves the agent in
    place. Acting in either goal cell restarts the agent in a uniform non-goal cell. The agent
    sees whether a wall is on its left, its right, both or neither, or that it is in a goal
    (``good``, ``bad``). States are numbered row by row from the top left, skipping the
    obstacle (pomdp-solve's ``4x3.95.POMDP``).

    Args:
        gamma: Discount (0.95 in pomdp-solve's file).
        step_reward: Reward of a non-goal cell.
    """
    cells = [(c, r) for r in range(3) for c in range(4) if (c, r) != (1, 1)]  # (column, row from top)
    at = {cell: i for i, cell in enumerate(cells)}
    good, bad = at[(3, 0)], at[(3, 1)]
    S = len(cells)
    start = np.array([0.0 if s in (good, bad) else 1.0 / (S - 2) for s in range(S)])
    moves = ((0, -1), (0, 1), (1, 0), (-1, 0))  # north, south, east, west (rows grow down)
    T = np.zeros((S, 4, S))
    for s, (c, r) in enumerate(cells):
        if s in (good, bad):
            T[s, :, :] = start
            continue
        for a, (dc, dr) in enumerate(moves):
            for (mc, mr), p in (((dc, dr), 0.8), ((dr, dc), 0.1), ((-dr, -dc), 0.1)):
                T[s, a, at.get((c + mc, r + mr), s)] += p
    Z = np.zeros((4, S, 6))  # left, right, neither, both, good, bad
    for s, (c, r) in enumerate(cells):
        left, right = (c - 1, r) not in at, (c + 1, r) not in at
        o = 4 if s == good else 5 if s == bad else 3 if left and right else 0 if left else 1 if right else 2
        Z[:, s, o] = 1.0
    R = np.full((S, 4), step_reward)
    R[good], R[bad] = 1.0, -1.0
    return FinitePOMDP(
        T, Z, R, gamma, start,
        actions=("n", "s", "e", "w"),
        observations=("left", "right", "neither", "both", "good", "bad"),
    )  # fmt: skip
