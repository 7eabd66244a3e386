"""Built-in MDPs: the lecture's robot on a line, Sutton & Barto's examples, random models, test beds.

The exploration test beds (RiverSwim, SixArms, DeepSea) are built in :mod:`bellkit.mdp.testbeds`
and listed here with the others, so ``bk.examples`` is the one catalogue.

Each function returns a validated :class:`~bellkit.mdp.FiniteMDP` and its docstring names the
source. The published numbers for each are reproduced in ``tests/mdp/test_examples.py``.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from bellkit._memory import model_bytes, require_memory
from bellkit._types import FloatArray, Seed
from bellkit.mdp.model import FiniteMDP
from bellkit.mdp.testbeds import RIVERSWIM_OSBAND_HORIZON, deep_sea, deep_sea_mapping, riverswim, six_arms
from bellkit.seeding import seed_sequence
from bellkit.specs import check_count, check_number

__all__ = [
    "BUILTIN",
    "RIVERSWIM_OSBAND_HORIZON",
    "car_rental",
    "deep_sea",
    "deep_sea_mapping",
    "gambler",
    "gridworld_4x4",
    "gridworld_5x5",
    "mdptoolbox_small",
    "random_mdp",
    "riverswim",
    "robot_line",
    "six_arms",
    "slow_grid",
]

#: Episode length of Osband, Russo and Van Roy's RiverSwim (TabulaRL's ``make_riverSwim(epLen=20)``).


def robot_line(gamma: float = 0.9, slip: float = 0.01) -> FiniteMDP:
    """The lecture's robot walking on a line (CIS5200 Lecture 24, Example "Robot on a line").

    Positions ``-1..5``; actions ``left`` and ``right`` are obeyed with probability 0.99 and
    reversed with probability 0.01 (``slip``); pushing against an end of the line leaves the robot
    there. ``R(0, left) = 1``, ``R(4, right) = 100``, all other rewards 0. The robot starts at 0.
    The transition function is written exactly as the lecture's piecewise ``T(s, a, s')``.

    Args:
        gamma: Discount factor (the lecture uses 0.9).
        slip: Probability that a command is reversed (the lecture's 0.01), in ``[0, 1]``.

    Raises:
        ValueError: If ``slip`` is not in ``[0, 1]``.
    """
    slip = float(check_number("slip", slip, low=0.0, high=1.0))
    lo, hi = -1, 5
    obey = 1.0 - slip

    def transition(s: int, a: str) -> dict[int, float]:
        def T(s_next: int) -> float:
            to_left, to_right = (obey, slip) if a == "left" else (slip, obey)
            if s_next == s == lo or (s_next == s - 1 and s != lo):
                return to_left
            if s_next == s == hi or (s_next == s + 1 and s != hi):
                return to_right
            return 0.0

        return {s_next: T(s_next) for s_next in range(lo, hi + 1) if T(s_next) > 0}

    def reward(s: int, a: str) -> float:
        if s == 0 and a == "left":
            return 1.0
        if s == 4 and a == "right":
            return 100.0
        return 0.0

    return FiniteMDP.from_function(range(lo, hi + 1), ["left", "right"], transition, reward, gamma, initial=0)


def _grid_moves(n_rows: int, n_cols: int) -> tuple[list[tuple[int, int]], dict[str, tuple[int, int]]]:
    cells = [(r, c) for r in range(n_rows) for c in range(n_cols)]
    moves = {"north": (-1, 0), "south": (1, 0), "east": (0, 1), "west": (0, -1)}
    return cells, moves


def gridworld_5x5(gamma: float = 0.9) -> FiniteMDP:
    """Sutton & Barto (2018), Example 3.5: the 5x5 gridworld with special states A and B.

    From A = (0, 1) every action moves to A' = (4, 1) with reward +10; from B = (0, 3) every action
    moves to B' = (2, 3) with reward +5. Other moves that would leave the grid keep the agent in
    place with reward -1; all other moves earn 0. States are ``(row, col)`` with row 0 on top.

    References:
        Sutton, R. S. and Barto, A. G. Reinforcement Learning: An Introduction, 2nd ed., 2018,
        Example 3.5 (Figure 3.2) and Example 3.8 (Figure 3.5).
    """
    cells, moves = _grid_moves(5, 5)
    special = {(0, 1): ((4, 1), 10.0), (0, 3): ((2, 3), 5.0)}

    def step(s: tuple[int, int], a: str) -> tuple[tuple[int, int], float]:
        if s in special:
            return special[s]
        r, c = s[0] + moves[a][0], s[1] + moves[a][1]
        if 0 <= r < 5 and 0 <= c < 5:
            return (r, c), 0.0
        return s, -1.0

    return FiniteMDP.from_function(
        cells, list(moves), lambda s, a: {step(s, a)[0]: 1.0}, lambda s, a: step(s, a)[1], gamma
    )


def gridworld_4x4(gamma: float = 1.0) -> FiniteMDP:
    """Sutton & Barto (2018), Example 4.1: the 4x4 gridworld with terminal corners.

    States 0..15 numbered row by row; 0 and 15 are terminal. Each move earns -1; moves off the grid
    leave the state unchanged. Undiscounted (``gamma = 1``).

    References:
        Sutton and Barto, Reinforcement Learning: An Introduction, 2nd ed., 2018, Example 4.1
        and Figure 4.1.
    """
    n = 4
    moves = {"north": (-1, 0), "south": (1, 0), "east": (0, 1), "west": (0, -1)}
    terminal = {0, n * n - 1}

    def transition(s: int, a: str) -> dict[int, float]:
        if s in terminal:
            return {s: 1.0}
        r, c = divmod(s, n)
        r2, c2 = r + moves[a][0], c + moves[a][1]
        return {r2 * n + c2 if 0 <= r2 < n and 0 <= c2 < n else s: 1.0}

    def reward(s: int, a: str) -> float:
        return 0.0 if s in terminal else -1.0

    return FiniteMDP.from_function(range(n * n), list(moves), transition, reward, gamma, terminal=terminal)


def gambler(p_heads: float = 0.4, goal: int = 100, gamma: float = 1.0) -> FiniteMDP:
    """Sutton & Barto (2018), Example 4.3: the gambler's problem.

    States are the capital ``0..goal`` (0 and ``goal`` terminal). Action ``k`` stakes ``k`` dollars,
    ``1 <= k <= min(s, goal - s)`` (the ``allowed`` mask); heads (probability ``p_heads``) wins the
    stake. Reaching the goal earns +1; everything else 0. The optimal value is the probability of
    winning.

    References:
        Sutton and Barto, Reinforcement Learning: An Introduction, 2nd ed., 2018, Example 4.3,
        Figure 4.3.
    """
    p_heads = check_number("p_heads", p_heads, low=0.0, high=1.0)
    if goal < 2:
        raise ValueError(f"goal must be at least 2, got {goal}")
    S, A = goal + 1, goal // 2
    stakes = np.arange(1, A + 1)
    T = np.zeros((S, A, S))
    R = np.zeros((S, A))
    allowed = np.zeros((S, A), dtype=bool)
    for s in range(S):
        for j, k in enumerate(stakes):
            if 0 < s < goal and k <= min(s, goal - s):
                allowed[s, j] = True
                T[s, j, s + k] += p_heads
                T[s, j, s - k] += 1 - p_heads
                R[s, j] = p_heads if s + k == goal else 0.0
            else:
                T[s, j, s] = 1.0
    terminal = np.zeros(S, dtype=bool)
    terminal[[0, goal]] = True
    return FiniteMDP(
        T,
        R,
        gamma,
        states=list(range(S)),
        actions=stakes.tolist(),
        terminal=terminal,
        allowed=allowed,
    )


def _rental_location(max_cars: int, request_mean: float, return_mean: float) -> tuple[FloatArray, FloatArray]:
    """Next-morning distribution and expected rentals at one location, by cars available.

    Returns ``P[m, n]`` (``m`` cars available for rent, ``n`` cars next day) and ``rented[m]``,
    with exact Poisson probabilities and the tail mass kept (all cars rented; capacity reached).
    """
    from scipy.stats import poisson

    n = max_cars + 1
    P = np.zeros((n, n))
    rented = np.zeros(n)
    for m in range(n):
        req = poisson.pmf(np.arange(m), request_mean)
        p_rent = np.append(req, poisson.sf(m - 1, request_mean))  # P(rent = j), j = 0..m
        rented[m] = float(np.dot(np.arange(m + 1), p_rent))
        for j, pj in enumerate(p_rent):
            left = m - j
            ret = poisson.pmf(np.arange(max_cars - left), return_mean)
            P[m, left:max_cars] += pj * ret
            P[m, max_cars] += pj * poisson.sf(max_cars - left - 1, return_mean)
    return P, rented


def car_rental(
    max_cars: int = 20,
    max_move: int = 5,
    rent: float = 10.0,
    move_cost: float = 2.0,
    request_means: tuple[float, float] = (3.0, 4.0),
    return_means: tuple[float, float] = (3.0, 2.0),
    gamma: float = 0.9,
) -> FiniteMDP:
    """Sutton & Barto (2018), Example 4.2: Jack's car rental.

    State ``(n1, n2)``: cars at each location at the end of the day. Action ``a`` in
    ``-max_move..max_move`` moves ``a`` cars from location 1 to 2 overnight (negative: 2 to 1) at
    ``move_cost`` each; only cars that exist can be moved (the ``allowed`` mask) and a location
    holds at most ``max_cars`` (extra cars disappear). Next day each location rents
    ``min(requests, cars)`` at ``rent`` each, requests ~ Poisson(3) and Poisson(4); returned cars
    ~ Poisson(3) and Poisson(2) are available the day after. Probabilities are exact, with the
    Poisson tail mass kept (not truncated).

    References:
        Sutton and Barto, Reinforcement Learning: An Introduction, 2nd ed., 2018, Example 4.2,
        Figure 4.2.
    """
    n = max_cars + 1
    P1, rent1 = _rental_location(max_cars, request_means[0], return_means[0])
    P2, rent2 = _rental_location(max_cars, request_means[1], return_means[1])
    moves = np.arange(-max_move, max_move + 1)
    S, A = n * n, moves.size
    T = np.zeros((n, n, A, n, n))
    R = np.zeros((n, n, A))
    allowed = np.zeros((n, n, A), dtype=bool)
    for n1 in range(n):
        for n2 in range(n):
            for j, a in enumerate(moves.tolist()):
                if a > n1 or -a > n2:
                    T[n1, n2, j, n1, n2] = 1.0
                    continue
                allowed[n1, n2, j] = True
                m1, m2 = min(n1 - a, max_cars), min(n2 + a, max_cars)
                T[n1, n2, j] = np.outer(P1[m1], P2[m2])
                R[n1, n2, j] = rent * (rent1[m1] + rent2[m2]) - move_cost * abs(a)
    states = [(n1, n2) for n1 in range(n) for n2 in range(n)]
    return FiniteMDP(
        T.reshape(S, A, S),
        R.reshape(S, A),
        gamma,
        states=states,
        actions=moves.tolist(),
        allowed=allowed.reshape(S, A),
    )


#: States generated together by :func:`random_mdp`. Each chunk draws from its own stream (child
#: ``c`` of the seed's ``SeedSequence``), so any block of states can be generated alone and comes
#: out the same (``ShardedMDP.random`` builds the model block by block on its workers).
RANDOM_CHUNK_STATES = 1 << 15

#: Above this many cells per chunk the distinct-successor draw by sorting keys runs in pieces.
_KEY_CELLS = 1 << 22


def random_mdp(
    n_states: int,
    n_actions: int,
    n_successors: int,
    seed: Seed = None,
    gamma: float = 0.9,
) -> FiniteMDP:
    """A random sparse MDP (the "Garnet" family of Archibald et al., 1995).

    Each pair ``(s, a)`` has ``n_successors`` distinct next states drawn uniformly, with
    probabilities drawn from a flat Dirichlet; rewards are uniform on ``[0, 1)``. ``T`` is sparse
    CSR with ``S*A*n_successors`` entries, so any size that fits in memory works: the arrays are
    allocated once at their final size and filled chunk by chunk (no dense or per-entry Python
    intermediate, and the model takes them without a copy). At ``S = 10^7``, ``A = 4``, ten
    successors, that is 4.8 GB of ``T``.

    References:
        Archibald, McKinnon and Thomas, "On the generation of Markov decision processes",
        Journal of the Operational Research Society, 1995.

    Raises:
        ValueError: If a size is not positive or ``n_successors > n_states``, or the model needs more
            memory than is available (estimated before anything is allocated).
    """
    root = _check_random_args(n_states, n_actions, n_successors, seed)
    S, A, k = int(n_states), int(n_actions), int(n_successors)
    require_memory(model_bytes(S, A, S * A * k), f"random_mdp({S}, {A}, {k})")
    rows = S * A
    index_dtype = np.int32 if S < 2**31 else np.int64
    indices = np.empty(rows * k, dtype=index_dtype)
    data = np.empty(rows * k, dtype=np.float64)
    R = np.empty((S, A), dtype=np.float64)

    def fill(c: int) -> None:
        lo = c * RANDOM_CHUNK_STATES
        hi = min(S, lo + RANDOM_CHUNK_STATES)
        idx, w, r = random_chunk(S, A, k, root, c)
        indices[lo * A * k : hi * A * k] = idx.ravel()
        data[lo * A * k : hi * A * k] = w.ravel()
        R[lo:hi] = r

    n_chunks = -(-S // RANDOM_CHUNK_STATES)
    if n_chunks == 1:
        fill(0)
    else:  # numpy's generators and sorts release the GIL: the chunks fill in parallel, each the same
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=min(n_chunks, os.cpu_count() or 1)) as pool:
            list(pool.map(fill, range(n_chunks)))
    indptr = np.arange(0, rows * k + 1, k, dtype=np.int64 if rows * k >= 2**31 else index_dtype)
    for arr in (indices, data, indptr, R):
        arr.flags.writeable = False  # read-only arrays are taken by the model as they are
    T = sp.csr_array((data, indices, indptr), shape=(rows, S))
    return FiniteMDP(T, R, gamma)


def _check_random_args(
    n_states: int, n_actions: int, n_successors: int, seed: Seed
) -> np.random.SeedSequence:
    for name, v in (
        ("n_states", n_states),
        ("n_actions", n_actions),
        ("n_successors", n_successors),
    ):
        check_count(name, v)
    if n_successors > n_states:
        raise ValueError(f"n_successors ({n_successors}) cannot exceed n_states ({n_states})")
    return seed_sequence(seed)


def random_chunk(
    n_states: int, n_actions: int, n_successors: int, root: np.random.SeedSequence, c: int
) -> tuple[np.ndarray, FloatArray, FloatArray]:
    """Chunk ``c`` of :func:`random_mdp`: successors ``(n, k)``, probabilities ``(n, k)``, rewards.

    ``n`` is the chunk's number of pairs (``A`` per state); the rewards have shape
    ``(states in the chunk, A)``.
    """
    S, A, k = n_states, n_actions, n_successors
    lo = c * RANDOM_CHUNK_STATES
    hi = min(S, lo + RANDOM_CHUNK_STATES)
    rows = (hi - lo) * A
    rng = np.random.default_rng(np.random.SeedSequence(root.entropy, spawn_key=(*root.spawn_key, c)))
    if k * k > S:
        # Many successors for few states: the first k of a random permutation (sorted keys).
        idx = np.empty((rows, k), dtype=np.int64)
        step = max(1, _KEY_CELLS // S)
        for i in range(0, rows, step):
            idx[i : i + step] = np.argsort(rng.random((min(step, rows - i), S)), axis=1)[:, :k]
        idx.sort(axis=1)
    else:
        # Few successors for many states: draw with replacement and redraw the rows with a repeat.
        idx = rng.integers(0, S, size=(rows, k))
        idx.sort(axis=1)
        dup = np.flatnonzero((idx[:, 1:] == idx[:, :-1]).any(axis=1))
        while dup.size:
            redraw = rng.integers(0, S, size=(dup.size, k))
            redraw.sort(axis=1)
            idx[dup] = redraw
            dup = dup[(redraw[:, 1:] == redraw[:, :-1]).any(axis=1)]
    w = rng.exponential(size=(rows, k))
    w /= w.sum(axis=1, keepdims=True)
    return idx, w, rng.random((hi - lo, A))


def slow_grid(n: int, gamma: float = 0.999, success: float = 0.9) -> FiniteMDP:
    """An ``n x n`` grid that mixes slowly: the standard test of planners as ``gamma -> 1``.

    States ``r * n + c`` row by row; actions up, down, left, right. A move succeeds with
    probability ``success`` and otherwise leaves the state unchanged; a move off the grid leaves
    it unchanged. Every step costs 1 (reward -1) until the absorbing goal in the corner
    ``(n - 1, n - 1)`` (a terminal state) is entered, so ``-V*(s)`` is the discounted expected
    time to reach the goal, about ``(manhattan distance) / success`` steps.

    Args:
        n: Grid side (``n * n`` states), at least 2.
        gamma: Discount factor.
        success: Probability that a move happens.

    Raises:
        ValueError: If ``n < 2``, ``success`` is not in ``(0, 1]``, or the model needs more memory than
            is available (estimated before anything is allocated).
    """
    n = check_count("n", n, low=2)
    success = check_number("success", success, low=0.0, high=1.0, low_open=True)
    S, A = int(n) * int(n), 4
    # built from a few S*A index arrays before the CSR arrays exist: about twice the model itself
    require_memory(2 * model_bytes(S, A, 2 * S * A), f"slow_grid({n})")
    r, c = np.divmod(np.arange(S), n)
    moves = (
        np.where(r > 0, np.arange(S) - n, np.arange(S)),
        np.where(r < n - 1, np.arange(S) + n, np.arange(S)),
        np.where(c > 0, np.arange(S) - 1, np.arange(S)),
        np.where(c < n - 1, np.arange(S) + 1, np.arange(S)),
    )
    target = np.stack(moves, axis=1).ravel()  # row s*A + a
    stay = np.repeat(np.arange(S), A)
    rows = np.arange(S * A)
    T = sp.csr_array(
        (np.concatenate([np.full(S * A, success), np.full(S * A, 1 - success)]),
         (np.concatenate([rows, rows]), np.concatenate([target, stay]))),
        shape=(S * A, S),
    )  # fmt: skip
    R = np.full((S, A), -1.0)
    return FiniteMDP(T, R, gamma, terminal=[S - 1])


def mdptoolbox_small(gamma: float = 0.9) -> FiniteMDP:
    """Pymdptoolbox's ``example.small()``: two states, two actions.

    ``P[a, s, s']`` = ``[[[0.5, 0.5], [0.8, 0.2]], [[0, 1], [0.1, 0.9]]]`` and
    ``R[s, a]`` = ``[[5, 10], [-1, 2]]`` in its layout. At ``gamma = 0.9`` its policy iteration
    gives ``V* = (42.4418604651163, 36.0465116279070)`` and policy ``(1, 0)``. Undiscounted, the
    optimal policy ``(1, 0)`` alternates ``0 -> 1`` (reward 10) and stays in 1 w.p. 0.2 (reward -1):
    stationary distribution ``(4/9, 5/9)``, gain ``35/9 = 3.8888...``. (pymdptoolbox's suite
    expects ``3.88523524641183`` from its ``RelativeValueIteration`` at its default
    ``epsilon = 0.01``: within that tolerance of 35/9.)

    References:
        Cordwell, Chadès et al., pymdptoolbox, ``mdptoolbox.example.small`` and
        ``src/tests/test_RelativeValueIteration.py``.
    """
    P = np.array([[[0.5, 0.5], [0.8, 0.2]], [[0.0, 1.0], [0.1, 0.9]]])
    R = np.array([[5.0, 10.0], [-1.0, 2.0]])
    return FiniteMDP(P.transpose(1, 0, 2), R, gamma)


#: Built-in models by the names the command line accepts.
BUILTIN: dict[str, Callable[..., FiniteMDP]] = {
    "robot-line": robot_line,
    "gridworld-5x5": gridworld_5x5,
    "gridworld-4x4": gridworld_4x4,
    "gambler": gambler,
    "car-rental": car_rental,
    "mdptoolbox-small": mdptoolbox_small,
}


#: SixArms: the probability that the hub's action ``a`` reaches arm ``a + 1``, and what each arm pays.
