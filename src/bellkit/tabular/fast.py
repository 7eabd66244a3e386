"""Driver of the compiled path: many seeds of one tabular learner on a FiniteMDP, in parallel.

The loop itself is :func:`bellkit.tabular.step.run_many`; this module turns a model and a
configuration into its typed inputs (:class:`~bellkit.tabular.step.Model`,
:class:`~bellkit.tabular.step.Learner`, :class:`~bellkit.tabular.step.Run`) and its outputs back
into arrays.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

import numpy as np

from bellkit._interrupt import interruptible
from bellkit._types import FloatArray, IntArray
from bellkit.mdp.model import FiniteMDP
from bellkit.tabular.config import TabularConfig
from bellkit.tabular.step import Model, run_many, seed_state

#: At most this many episode records are kept in total (the most recent ones per seed).
EPISODE_RECORDS = 10_000_000


def kernels_loaded() -> bool:
    """Whether this process has the compiled learner ready (compiled, or loaded from numba's cache)."""
    step = sys.modules.get("bellkit.tabular.step")
    return step is not None and bool(step.run_many.signatures)


def compiled_model(mdp: FiniteMDP) -> Model:
    """``mdp`` as the compiled driver samples it (``T`` in CSR with per-row cumulative sums).

    Raises:
        ValueError: If ``T`` has a uniform part too large to expand.
    """
    if mdp.uniform is not None:
        if mdp.n_states * mdp.n_actions * mdp.n_states > 10_000_000:
            raise ValueError(
                "the compiled learner needs T explicit; this model's uniform part is too large to expand"
            )
        mdp = mdp.to_dense()
    S, A = mdp.n_states, mdp.n_actions
    T = mdp.csr()
    for_rows = np.repeat(np.arange(T.shape[0]), np.diff(T.indptr))
    # Per-row cumulative probabilities (a cumulative sum restarted at each row).
    total = np.cumsum(T.data)
    row_start = np.concatenate([[0.0], total])[T.indptr[:-1]]
    return Model(
        indptr=T.indptr.astype(np.int64),
        indices=T.indices.astype(np.int64),
        cum=total - row_start[for_rows],
        reward=mdp.entry_rewards(),
        terminal=np.ascontiguousarray(mdp.terminal, dtype=np.bool_),
        init_cdf=np.cumsum(mdp.initial),
        allowed=np.ones((S, A), dtype=np.bool_) if mdp.allowed is None else np.ascontiguousarray(mdp.allowed),
    )


def learn_compiled(
    mdp: FiniteMDP, config: TabularConfig, seeds: Sequence[int], checkpoints: IntArray
) -> tuple[FloatArray, FloatArray, IntArray, list[FloatArray], list[IntArray], float]:
    """Run ``config`` for every seed with the compiled driver; returns what ``learn`` assembles."""
    model = compiled_model(mdp)
    learner = config.learner(mdp.gamma)
    run = config.run(checkpoints)
    S, A, n = mdp.n_states, mdp.n_actions, len(seeds)
    states = np.stack([seed_state(s) for s in seeds])
    cap = int(max(1, min(config.steps, EPISODE_RECORDS // n)))
    Q = np.empty((n, S, A))
    Q2 = np.empty((n, S, A))
    N = np.zeros((n, S, A), dtype=np.int64)
    snaps = np.zeros((n, len(checkpoints), S, A))
    visits = np.zeros((n, len(checkpoints), S, A), dtype=np.int64)
    ep_ret = np.zeros((n, cap))
    ep_len = np.zeros((n, cap), dtype=np.int64)
    n_eps = np.zeros(n, dtype=np.int64)
    if not run_many.signatures:
        # Compile (or load from the cache) on a one-step copy first, so ``seconds`` excludes it.
        warm = run._replace(steps=1, checkpoints=np.array([1], dtype=np.int64))
        interruptible(
            "learn", run_many, model, learner, warm, states[:1].copy(), Q[:1].copy(), Q2[:1].copy(),
            N[:1].copy(), np.zeros((1, 1, S, A)), np.zeros((1, 1, S, A), dtype=np.int64),
            ep_ret[:1].copy(), ep_len[:1].copy(), n_eps[:1].copy(),
        )  # fmt: skip
    start = time.perf_counter()
    interruptible(
        "learn", run_many, model, learner, run, states, Q, Q2, N, snaps, visits, ep_ret, ep_len, n_eps
    )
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
    return Q, snaps, visits, rets, lens, seconds
