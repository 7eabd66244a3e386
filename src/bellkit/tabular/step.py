"""One step of the Q-learning family, written once for both drivers.

Every rule the tabular learners follow lives here as a plain function that numba also compiles
(``register_jitable``): the schedules, the step sizes, the four targets, the exploration rules,
tie-breaking, sampling a transition, and the two halves of a step, :func:`act` and :func:`update`.
The Python driver (:mod:`bellkit.tabular.q_learning`) calls them on lists; the compiled driver at
the bottom of this file (:func:`run_many`) calls them on arrays. Both draw their random numbers
from the same per-seed xoroshiro128+ stream (:func:`stream` hands the Python driver the numbers the
compiled generator produces), so on a :class:`~bellkit.mdp.FiniteMDP` the two drivers give the same
tables, returns and curves bit for bit.

The compiled driver lives in this file, not beside its caller, because numba's cache is keyed on
the file of the compiled function: with the rules elsewhere, editing a rule would leave a stale
kernel in the cache.

Codes: algorithm 0 Q-learning, 1 SARSA, 2 Expected SARSA, 3 Double Q; exploration 0
epsilon-greedy, 1 softmax, 2 UCB; schedule 0 constant, 1 linear, 2 exponential; step size 0
constant, 1 ``1 / N^omega``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from typing import Any, NamedTuple, TypeAlias

import numpy as np
from numba import njit, prange
from numba.extending import overload, register_jitable

from bellkit._cache import numba_cache
from bellkit.choice import epsilon_greedy_weight as _epsilon_greedy_weight

#: numba's on-disk cache, where a writable folder exists (bellkit._cache).
CACHE = numba_cache()

__all__ = [
    "Learner",
    "Model",
    "Run",
    "act",
    "action_probabilities",
    "argmax_random",
    "as_stream",
    "double_q_target",
    "epsilon_greedy",
    "expected_sarsa_target",
    "q_learning_target",
    "random_allowed",
    "run_many",
    "sample_index",
    "sarsa_target",
    "schedule_value",
    "seed_state",
    "select_action",
    "softmax_draw",
    "step_size",
    "stream",
    "td_update",
    "update",
]

#: One state's values (or counts): a list in the Python driver, a 1-d array in the compiled one.
Row: TypeAlias = Any
#: ``(S, A)`` values or counts: a list of lists, or a 2-d array.
Table: TypeAlias = Any

Q_LEARNING, SARSA, EXPECTED_SARSA, DOUBLE_Q = 0, 1, 2, 3
EPSILON_GREEDY, SOFTMAX, UCB = 0, 1, 2

# Module constants, not ``math.inf`` looked up in the loops: compiled, each ``-math.inf`` costs tens of ns.
INF = float("inf")
NEG_INF = float("-inf")


class Learner(NamedTuple):
    """The learner's rule, as numbers both drivers read (built by ``TabularConfig.learner``)."""

    algorithm: int
    """0 Q-learning, 1 SARSA, 2 Expected SARSA, 3 Double Q."""
    explore: int
    """0 epsilon-greedy, 1 softmax, 2 UCB."""
    schedule_kind: int
    """The exploration parameter's schedule: 0 constant, 1 linear, 2 exponential."""
    schedule_start: float
    schedule_end: float
    schedule_rate: float
    """Ramp length (linear) or decay per step (exponential)."""
    step_kind: int
    """0 constant ``alpha``, 1 ``1 / N^omega``."""
    step_param: float
    """``alpha`` or ``omega``."""
    gamma: float


class Model(NamedTuple):
    """A FiniteMDP as the compiled driver samples it: ``T`` in CSR with per-row cumulative sums."""

    indptr: Any
    """Row ``s * A + a`` of ``T`` holds entries ``indptr[row]:indptr[row + 1]``."""
    indices: Any
    """Next state of each entry."""
    cum: Any
    """Cumulative probability within each row."""
    reward: Any
    """What a step to each entry pays (``R[s, a]``, or the model's transition reward)."""
    terminal: Any
    """``(S,)`` booleans."""
    init_cdf: Any
    """Cumulative initial distribution ``(S,)``."""
    allowed: Any
    """``(S, A)`` booleans (all true without a mask)."""


class Run(NamedTuple):
    """How long one run is and what it records."""

    q_init: float
    steps: int
    max_len: int
    """Truncate episodes after this many steps; 0: never."""
    checkpoints: Any
    """Steps (int64, increasing) after which Q is snapshotted."""


# ---------------------------------------------------------------------- random numbers
_TWO53 = 1.0 / 9007199254740992.0
BLOCK = 4096


def uniform(stream: Any) -> float:
    """A double in [0, 1): the iterator's next number in Python; compiled, xoroshiro128+ on ``uint64[2]``."""
    return next(stream)  # type: ignore[no-any-return]


@overload(uniform, inline="always")
def _uniform_compiled(st: Any) -> Any:
    def impl(st: Any) -> float:
        s0 = st[0]
        s1 = st[1]
        result = s0 + s1
        s1 ^= s0
        st[0] = ((s0 << np.uint64(24)) | (s0 >> np.uint64(40))) ^ s1 ^ (s1 << np.uint64(16))
        st[1] = (s1 << np.uint64(37)) | (s1 >> np.uint64(27))
        return float(result >> np.uint64(11)) * _TWO53

    return impl


@njit(cache=CACHE)
def fill(st: Any, out: Any) -> None:
    """The next ``len(out)`` numbers of the stream with state ``st`` (advanced in place)."""
    for i in range(out.shape[0]):
        out[i] = uniform(st)


def seed_state(seed: int) -> np.ndarray:
    """The xoroshiro128+ state ``uint64[2]`` of the run with integer seed ``seed``."""
    st = np.random.SeedSequence(seed).generate_state(2, np.uint64)
    if not st.any():
        st[0] = 1  # xoroshiro's one forbidden state
    return st


def stream(seed: int) -> Iterator[float]:
    """The Python driver's view of a run's stream: the numbers the compiled generator draws.

    An iterator (``next`` is all a draw costs), refilled a block at a time by :func:`fill`.
    """
    state = seed_state(seed)

    def block(_: object) -> list[float]:
        out = np.empty(BLOCK)
        fill(state, out)
        numbers: list[float] = out.tolist()
        return numbers

    return itertools.chain.from_iterable(map(block, itertools.repeat(None)))


def as_stream(rng: Any) -> Iterator[float]:
    """Anything with ``random()`` (``random.Random``, a numpy Generator) as a stream of numbers."""
    return iter(rng.random, None)


@register_jitable
def sample_index(cum: Row, lo: int, hi: int, stream: Any) -> int:
    """An index in ``[lo, hi)`` drawn by the cumulative weights ``cum[lo:hi]`` (one draw)."""
    u = uniform(stream) * cum[hi - 1]
    for k in range(lo, hi):
        if u < cum[k]:
            return k
    return hi - 1


# ---------------------------------------------------------------------- schedules, step sizes
@register_jitable
def schedule_value(kind: int, start: float, end: float, rate: float, t: int) -> float:
    """A schedule at step ``t``.

    Constant: ``start``; linear: from ``start`` to ``end`` over ``rate`` steps, then ``end``;
    exponential: ``max(end, start * rate^t)``.
    """
    if kind == 0:
        return start
    if kind == 1:
        frac = min(1.0, t / rate)
        return start + frac * (end - start)
    return max(end, start * math.exp(t * math.log(rate)))


@register_jitable
def step_size(kind: int, param: float, n: int) -> float:
    """``alpha`` at the ``n``-th visit of a pair: ``param`` (constant) or ``1 / n^param``."""
    if kind == 0:
        return param
    return float(1.0 / float(n) ** param)


# ---------------------------------------------------------------------- targets
@register_jitable
def td_update(q: float, target: float, alpha: float) -> float:
    """``(1 - alpha) q + alpha target``: the lecture's update, equal to ``q - alpha (q - target)``."""
    return (1.0 - alpha) * q + alpha * target


@register_jitable
def q_learning_target(r: float, q_next: Row, gamma: float, terminated: bool) -> float:
    """``r + gamma max_a' Q(s', a')`` (Watkins, 1989; the lecture's Algorithm 2)."""
    return r if terminated else r + gamma * max(q_next)


@register_jitable
def sarsa_target(r: float, q_next: Row, a_next: int, gamma: float, terminated: bool) -> float:
    """``r + gamma Q(s', a')`` with ``a'`` the action actually taken next (Rummery and Niranjan, 1994)."""
    return r if terminated else r + gamma * q_next[a_next]


@register_jitable
def expected_sarsa_target(r: float, q_next: Row, probs_next: Row, gamma: float, terminated: bool) -> float:
    """``r + gamma sum_a' pi(a'|s') Q(s', a')`` over the actions with ``pi > 0`` (van Seijen et al., 2009)."""
    if terminated:
        return r
    acc = 0.0
    for b in range(len(q_next)):
        if probs_next[b] > 0:
            acc += probs_next[b] * q_next[b]
    return r + gamma * acc


@register_jitable
def double_q_target(r: float, q_select: Row, q_evaluate: Row, gamma: float, terminated: bool) -> float:
    """``r + gamma Q_B(s', argmax_a' Q_A(s', a'))`` (van Hasselt, 2010); ties to the lowest index."""
    if terminated:
        return r
    best = 0
    for b in range(1, len(q_select)):
        if q_select[b] > q_select[best]:
            best = b
    return r + gamma * float(q_evaluate[best])


# ---------------------------------------------------------------------- exploration
# Tie-breaking has one implementation per backend: list builtins in Python, loops compiled. Both
# take the k-th maximal (or allowed) action with k = int(u * count), so they agree bit for bit.
def argmax_random(values: Row, stream: Any) -> int:
    """Index of a maximal value, uniformly among ties (one draw, only when there is a tie)."""
    best = max(values)
    n_tied = values.count(best)
    if n_tied == 1:
        return int(values.index(best))
    k = int(uniform(stream) * n_tied)
    return [a for a, v in enumerate(values) if v == best][k]


@overload(argmax_random)
def _argmax_random_compiled(values: Any, stream: Any) -> Any:
    def impl(values: Any, stream: Any) -> int:
        A = len(values)
        best = values[0]
        n_tied = 1
        for a in range(1, A):
            if values[a] > best:
                best = values[a]
                n_tied = 1
            elif values[a] == best:
                n_tied += 1
        k = 0 if n_tied == 1 else int(uniform(stream) * n_tied)
        for a in range(A):
            if values[a] == best:
                if k == 0:
                    return a
                k -= 1
        return A - 1

    return impl


def random_allowed(q: Row, stream: Any) -> int:
    """A uniformly random action among the allowed ones (``Q > -inf``; all of them without a mask)."""
    n_masked = q.count(NEG_INF)
    k = int(uniform(stream) * (len(q) - n_masked))
    if n_masked == 0:
        return k
    allowed = [a for a, v in enumerate(q) if v != NEG_INF]
    return allowed[k] if allowed else len(q) - 1  # no action allowed (a terminal state): any will do


@overload(random_allowed)
def _random_allowed_compiled(q: Any, stream: Any) -> Any:
    def impl(q: Any, stream: Any) -> int:
        A = len(q)
        n = 0
        for a in range(A):
            if q[a] != NEG_INF:
                n += 1
        k = int(uniform(stream) * n)
        return k if n == A else _kth_allowed(q, k)

    return impl


@register_jitable
def _kth_allowed(q: Any, k: int) -> int:
    """The ``k``-th action with ``Q > -inf`` (the last action when there are fewer)."""
    for a in range(len(q)):
        if q[a] != NEG_INF:
            if k == 0:
                return a
            k -= 1
    return len(q) - 1


@register_jitable
def ucb_scores(q: Row, counts: Row, c: float, out: Row) -> Row:
    """``Q + c sqrt(ln N(s) / N(s, a))`` into ``out``; ``inf`` untried, ``-inf`` disallowed."""
    n = 0
    for a in range(len(q)):
        n += counts[a]
    log_n = math.log(n) if n > 0 else 0.0
    for a in range(len(q)):
        if q[a] == NEG_INF:
            out[a] = NEG_INF
        elif counts[a] > 0:
            out[a] = q[a] + c * math.sqrt(log_n / counts[a])
        else:
            out[a] = INF
    return out


@register_jitable
def softmax_weights(q: Row, temperature: float, out: Row) -> float:
    """``exp((Q - max Q) / temperature)`` into ``out``; returns their sum."""
    top = max(q)
    total = 0.0
    for a in range(len(q)):
        out[a] = math.exp((q[a] - top) / temperature)
        total += out[a]
    return total


@register_jitable(inline="always")
def select_action(q: Row, explore: int, value: float, counts: Row, stream: Any, tmp: Row) -> int:
    """Draw an action from the values ``q`` of one state.

    Epsilon-greedy (``value`` = epsilon): a random allowed action with probability epsilon, else a
    greedy one with ties at random (the lecture's ``select_action``). Softmax (``value`` = the
    temperature): ``P(a)`` proportional to ``exp(Q(s, a) / value)``. UCB (``value`` = c): the
    largest ``Q + bonus``, untried actions first, ties at random.
    """
    # Each rule is its own small function: compiled, small functions inline into the loop, and a
    # call that passes an array costs a reference count that inlining removes.
    if explore == EPSILON_GREEDY:
        return epsilon_greedy(q, value, stream)
    if explore == SOFTMAX:
        return softmax_draw(q, value, stream, tmp)
    return argmax_random(ucb_scores(q, counts, value, tmp), stream)


@register_jitable
def epsilon_greedy(q: Row, epsilon: float, stream: Any) -> int:
    """A random allowed action with probability ``epsilon``, else a greedy one (ties at random)."""
    if uniform(stream) < epsilon:
        return random_allowed(q, stream)
    return argmax_random(q, stream)


@register_jitable
def softmax_draw(q: Row, temperature: float, stream: Any, tmp: Row) -> int:
    """An action with ``P(a)`` proportional to ``exp(Q(s, a) / temperature)`` (one draw)."""
    total = softmax_weights(q, temperature, tmp)
    u = uniform(stream)
    acc = 0.0
    for a in range(len(q)):
        acc += tmp[a] / total
        if u < acc:
            return a
    return len(q) - 1


epsilon_greedy_weight = register_jitable(_epsilon_greedy_weight)
"""``bellkit.choice.epsilon_greedy_weight``, the one epsilon-greedy rule, for the compiled kernels."""


@register_jitable
def action_probabilities(q: Row, explore: int, value: float, counts: Row, out: Row, tmp: Row) -> Row:
    """The probabilities with which :func:`select_action` picks each action, into ``out``."""
    A = len(q)
    if explore == SOFTMAX:
        total = softmax_weights(q, value, out)
        for a in range(A):
            out[a] /= total
        return out
    vals = q if explore == EPSILON_GREEDY else ucb_scores(q, counts, value, tmp)
    best = max(vals)
    n_tied = 0
    n_allowed = 0
    for a in range(A):
        if vals[a] == best:
            n_tied += 1
        if q[a] != NEG_INF:
            n_allowed += 1
    epsilon = value if explore == EPSILON_GREEDY else 0.0  # UCB: all on its greedy set
    n_allowed = max(n_allowed, 1)  # a state with no allowed action: its ties take it all, as before
    for a in range(A):
        out[a] = epsilon_greedy_weight(vals[a] == best, q[a] != NEG_INF, n_tied, n_allowed, epsilon)
    return out


# ---------------------------------------------------------------------- one step
@register_jitable(inline="always")
def act(
    Q: Table, Q2: Table, N: Table, s: int, t: int, learner: Learner, stream: Any, buf: Row, tmp: Row
) -> int:
    """The behaviour policy's action in state ``s`` at step ``t``."""
    value = schedule_value(
        learner.schedule_kind, learner.schedule_start, learner.schedule_end, learner.schedule_rate, t
    )
    if learner.algorithm == DOUBLE_Q:  # Double Q acts on Q_A + Q_B
        for b in range(len(buf)):
            buf[b] = Q[s][b] + Q2[s][b]
        return select_action(buf, learner.explore, value, N[s], stream, tmp)
    return select_action(Q[s], learner.explore, value, N[s], stream, tmp)


@register_jitable(inline="always")
def update(
    Q: Table,
    Q2: Table,
    N: Table,
    s: int,
    a: int,
    r: float,
    s2: int,
    terminated: bool,
    t: int,
    learner: Learner,
    stream: Any,
    buf: Row,
    tmp: Row,
    probs: Row,
) -> int:
    """The update after transition ``(s, a, r, s2)`` at step ``t``; returns SARSA's ``a'`` (else -1).

    ``Q(s, a) <- (1 - alpha) Q(s, a) + alpha target`` with ``alpha`` from the visit count and the
    algorithm's target. SARSA draws ``a'`` (at step ``t + 1``) before the update (Sutton and Barto,
    Section 6.4); Double Q-learning flips a fair coin for the table it updates.
    """
    # Rows are indexed afresh in each statement (``Q[s][a]``, not a row kept in a variable): compiled,
    # a row is a view whose reference count costs an atomic operation unless it dies in the statement.
    N[s][a] += 1
    alpha = step_size(learner.step_kind, learner.step_param, N[s][a])
    gamma = learner.gamma
    a_next = -1
    if learner.algorithm == Q_LEARNING:
        target = q_learning_target(r, Q[s2], gamma, terminated)
    elif learner.algorithm == SARSA:
        a_next = act(Q, Q2, N, s2, t + 1, learner, stream, buf, tmp)
        target = sarsa_target(r, Q[s2], a_next, gamma, terminated)
    elif learner.algorithm == EXPECTED_SARSA:
        value = schedule_value(
            learner.schedule_kind, learner.schedule_start, learner.schedule_end, learner.schedule_rate, t + 1
        )
        p = action_probabilities(Q[s2], learner.explore, value, N[s2], probs, tmp)
        target = expected_sarsa_target(r, Q[s2], p, gamma, terminated)
    elif uniform(stream) < 0.5:  # Double Q: update table A with B's value of A's argmax
        Q[s][a] = td_update(Q[s][a], double_q_target(r, Q[s2], Q2[s2], gamma, terminated), alpha)
        return a_next
    else:  # ... or table B with A's value of B's argmax
        Q2[s][a] = td_update(Q2[s][a], double_q_target(r, Q2[s2], Q[s2], gamma, terminated), alpha)
        return a_next
    Q[s][a] = td_update(Q[s][a], target, alpha)
    return a_next


# ---------------------------------------------------------------------- the compiled driver
@njit(cache=CACHE)
def _snapshot(Q: Table, Q2: Table, double: bool, out: Table) -> None:
    S, A = Q.shape
    for x in range(S):
        for y in range(A):
            out[x, y] = (Q[x, y] + Q2[x, y]) / 2 if double else Q[x, y]


@njit(cache=CACHE)
def run_seed(
    model: Model,
    learner: Learner,
    run: Run,
    st: Any,
    Q: Table,
    Q2: Table,
    N: Table,
    snaps: Any,
    visits: Any,
    ep_ret: Any,
    ep_len: Any,
) -> int:
    """One run sampling transitions from ``model``; returns the number of finished episodes.

    The loop of :func:`bellkit.tabular.q_learning._run_python`, with ``env.step`` replaced by a draw
    from ``T``. ``st`` is the stream's state (advanced in place); ``Q`` receives the final table
    (``Q2`` is work space, ``N`` the visit counts), ``snaps`` and ``visits`` the snapshots of Q and
    N, and ``ep_ret`` and ``ep_len`` are rings holding the most recent episodes.
    """
    S, A = Q.shape
    # Locals, not bundle fields, in the loop: reading an array out of a tuple costs a reference count.
    indptr, indices, cum, reward, terminal, init_cdf, allowed = model
    checkpoints, max_len = run.checkpoints, run.max_len
    double = learner.algorithm == DOUBLE_Q
    for s in range(S):
        for a in range(A):
            Q[s, a] = run.q_init if allowed[s, a] else NEG_INF  # disallowed: never greedy nor a target
            Q2[s, a] = Q[s, a]
            N[s, a] = 0
    buf = np.empty(A)
    tmp = np.empty(A)
    probs = np.empty(A)
    cap = ep_ret.shape[0]
    n_eps = 0
    ck = 0
    n_ck = checkpoints.shape[0]
    s = sample_index(init_cdf, 0, S, st)
    a = -1  # no action chosen yet
    ret = 0.0
    length = 0
    for t in range(run.steps):
        if a < 0:
            a = act(Q, Q2, N, s, t, learner, st, buf, tmp)
        row = s * A + a
        k = sample_index(cum, indptr[row], indptr[row + 1], st)
        s2 = indices[k]
        r = reward[k]
        terminated = terminal[s2]
        length += 1
        truncated = max_len > 0 and length >= max_len
        a_next = update(Q, Q2, N, s, a, r, s2, terminated, t, learner, st, buf, tmp, probs)
        ret += r
        if ck < n_ck and t + 1 == checkpoints[ck]:
            _snapshot(Q, Q2, double, snaps[ck])
            visits[ck] = N
            ck += 1
        if terminated or truncated:
            ep_ret[n_eps % cap] = ret
            ep_len[n_eps % cap] = length
            n_eps += 1
            ret = 0.0
            length = 0
            s = sample_index(init_cdf, 0, S, st)
            a = -1
        else:
            s = s2
            a = a_next  # SARSA's a' (drawn in the update); -1 for the others
    if double:
        _snapshot(Q, Q2, double, Q)
    return n_eps


@njit(parallel=True, cache=CACHE, nogil=True)
def run_many(
    model: Model,
    learner: Learner,
    run: Run,
    states: Any,
    Q: Any,
    Q2: Any,
    N: Any,
    snaps: Any,
    visits: Any,
    ep_ret: Any,
    ep_len: Any,
    n_eps: Any,
) -> None:
    """:func:`run_seed` for every seed (row of ``states``), in parallel over seeds."""
    for i in prange(states.shape[0]):
        n_eps[i] = run_seed(
            model, learner, run, states[i], Q[i], Q2[i], N[i], snaps[i], visits[i], ep_ret[i], ep_len[i]
        )
