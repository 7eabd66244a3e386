"""Driver of the compiled fast path: many seeds of one tabular learner on a FiniteMDP, in parallel."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from bellkit._types import FloatArray, IntArray
from bellkit.mdp.model import FiniteMDP
from bellkit.tabular.q_learning import ALGORITHMS, TabularConfig

#: At most this many episode records are kept in total (the most recent ones per seed).
EPISODE_RECORDS = 10_000_000


def kernels_loaded() -> bool:
    """Whether this process has the compiled learner ready (compiled, or loaded from numba's cache)."""
    import sys

    kernels = sys.modules.get("bellkit.tabular._kernels")
    return kernels is not None and bool(kernels.run_many.signatures)


def learn_compiled(
    mdp: FiniteMDP, config: TabularConfig, seeds: Sequence[int], checkpoints: IntArray
) -> tuple[FloatArray, FloatArray, list[FloatArray], list[IntArray], float]:
    """Run ``config`` for every seed with the numba kernel; returns what ``learn`` assembles.

    Raises:
        ValueError: If the model has an action mask (not supported by the tabular learners yet).
    """
    from bellkit.tabular._kernels import run_many

    if mdp.uniform is not None:
        if mdp.n_states * mdp.n_actions * mdp.n_states > 10_000_000:
            raise ValueError(
                "the compiled learner needs T explicit; this model's uniform part is too large to expand"
            )
        mdp = mdp.to_dense()
    S, A, n = mdp.n_states, mdp.n_actions, len(seeds)
    T = mdp.csr()
    cum = np.empty_like(T.data)
    for_rows = np.repeat(np.arange(T.shape[0]), np.diff(T.indptr))
    # Per-row cumulative probabilities (a cumulative sum restarted at each row).
    total = np.cumsum(T.data)
    row_start = np.concatenate([[0.0], total])[T.indptr[:-1]]
    cum[:] = total - row_start[for_rows]
    explore, step = config.exploration, config.step_size
    sched = np.array(explore.schedule.params(), dtype=np.float64)
    if explore.kind == 1 and min(sched[1], sched[2]) <= 0:
        raise ValueError(f"softmax temperature must stay positive, got schedule {explore.schedule}")
    step_kind, step_param = step.params()
    states = np.array(
        [np.random.SeedSequence(s).generate_state(2, np.uint64) for s in seeds], dtype=np.uint64
    )
    states[(states == 0).all(axis=1), 0] = 1  # xoroshiro's one forbidden state
    cap = int(max(1, min(config.steps, EPISODE_RECORDS // n)))
    Q = np.empty((n, S, A))
    Q2 = np.empty((n, S, A))
    N = np.zeros((n, S, A), dtype=np.int64)
    snaps = np.zeros((n, len(checkpoints), S, A))
    ep_ret = np.zeros((n, cap))
    ep_len = np.zeros((n, cap), dtype=np.int64)
    n_eps = np.zeros(n, dtype=np.int64)
    args = (
        T.indptr.astype(np.int64),
        T.indices.astype(np.int64),
        cum,
        np.ascontiguousarray(mdp.R),
        mdp.gamma,
        mdp.terminal,
        np.cumsum(mdp.initial),
        np.ones((S, A), dtype=bool) if mdp.allowed is None else np.ascontiguousarray(mdp.allowed),
        ALGORITHMS.index(config.algorithm),
        explore.kind,
        sched,
        step_kind,
        float(step_param),
        float(config.q_init),
        int(config.steps),
        int(config.max_episode_steps or 0),
        checkpoints.astype(np.int64),
    )
    if not run_many.signatures:
        # Compile (or load from the cache) on a one-step copy first, so ``seconds`` excludes it.
        warm = (*args[:14], 1, *args[15:16], np.array([1], dtype=np.int64))
        run_many(
            *warm, states[:1].copy(), Q[:1].copy(), Q2[:1].copy(), N[:1].copy(),
            np.zeros((1, 1, S, A)), ep_ret[:1].copy(), ep_len[:1].copy(), n_eps[:1].copy(),
        )  # fmt: skip
    start = time.perf_counter()
    run_many(*args, states, Q, Q2, N, snaps, ep_ret, ep_len, n_eps)
    seconds = time.perf_counter() - start
    rets, lens = [], []
    for i in range(n):
        k = int(n_eps[i])
        if k <= cap:
            rets.append(ep_ret[i, :k].copy())
            lens.append(ep_len[i, :k].copy())
        else:  # ring buffer: the most recent `cap` episodes, oldest first
            order = (np.arange(cap) + k) % cap
            rets.append(ep_ret[i, order])
            lens.append(ep_len[i, order])
    return Q, snaps, rets, lens, seconds
