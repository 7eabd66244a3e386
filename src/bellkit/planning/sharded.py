"""Models too large for one machine: rows built in blocks where they are used, swept on Ray actors.

A :class:`ShardedMDP` is a recipe, not a matrix: ``build_block(lo, hi)`` returns the CSR rows and
rewards of states ``lo..hi-1``, and each Ray actor builds and keeps only its own blocks. A sweep
of value iteration broadcasts ``V`` once through Ray's object store, each actor applies the
Bellman operator to its rows with the same compiled kernel as the local solver, and the driver
gathers the new values and applies the same stopping rule and certificate as
:func:`~bellkit.planning.value_iteration`.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp

from bellkit._types import FloatArray, Seed
from bellkit.mdp.model import FiniteMDP
from bellkit.planning._common import Stopping, certified_iteration, certified_solution, check_args
from bellkit.planning.solution import Solution
from bellkit.specs import check_count, check_number

__all__ = ["BuildBlock", "ShardedMDP", "ray_value_iteration"]

BuildBlock = Callable[[int, int], tuple[Any, Any]]
"""``build_block(lo, hi) -> (T_rows, R_rows)``: CSR ``((hi - lo) * A, S)`` and ``(hi - lo, A)``."""

#: Tolerance on the row sums of a block (as :class:`~bellkit.mdp.FiniteMDP` checks them).
_ROW_SUM_TOLERANCE = 1e-8


class ShardedMDP:
    """An MDP ``(S, A, T, R, gamma)`` whose rows are built block by block, where they are needed.

    Args:
        n_states: ``S``.
        n_actions: ``A``.
        gamma: Discount factor in ``[0, 1)``.
        build_block: ``build_block(lo, hi)`` returns ``(T_rows, R_rows)``: a sparse matrix of
            shape ``((hi - lo) * A, S)`` whose row ``(s - lo) * A + a`` is ``T[s, a, :]`` (state
            first, as in :class:`~bellkit.mdp.FiniteMDP`), and rewards ``(hi - lo, A)``. It must be
            picklable (a module-level function or a ``functools.partial`` of one) and give the
            same rows every time: it runs on the workers.
        blocks: How many contiguous blocks of (nearly) equal size, or the boundaries
            ``[0, b_1, ..., S]``.

    Every block is validated where it is built (shape, finite, non-negative, rows summing to 1).
    There are no terminal states, action masks or uniform parts here: model an absorbing state
    as a self-loop with reward 0 (its value is 0 as a terminal state's is).

    Raises:
        ValueError: For a size, discount or block layout out of range.
    """

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        gamma: float,
        build_block: BuildBlock,
        blocks: int | Sequence[int],
    ) -> None:
        n_states, n_actions = check_count("n_states", n_states), check_count("n_actions", n_actions)
        form = "in [0, 1) for a sharded model"
        gamma = check_number("gamma", gamma, low=0.0, high=1.0, high_open=True, allowed=form)
        if not callable(build_block):
            raise TypeError(f"build_block must be callable as build_block(lo, hi), got {build_block!r}")
        self.n_states = int(n_states)
        self.n_actions = int(n_actions)
        self.gamma = float(gamma)
        self.build_block = build_block
        self.blocks: tuple[tuple[int, int], ...] = _block_bounds(self.n_states, blocks)

    @classmethod
    def random(
        cls,
        n_states: int,
        n_actions: int,
        n_successors: int,
        seed: Seed = None,
        gamma: float = 0.9,
        blocks: int | Sequence[int] = 2,
    ) -> ShardedMDP:
        """The model of ``random_mdp(n_states, n_actions, n_successors, seed=seed, gamma=gamma)``, in blocks.

        Each block is generated on its own from the same per-chunk random streams, so
        ``ShardedMDP.random(..., seed=s).gather() == random_mdp(..., seed=s)`` for any blocks.
        """
        from bellkit.mdp.examples import _check_random_args

        root = _check_random_args(n_states, n_actions, n_successors, seed)
        build = RandomBlocks(int(n_states), int(n_actions), int(n_successors), root)
        return cls(n_states, n_actions, gamma, build, blocks)

    def __setattr__(self, name: str, value: object) -> None:
        if hasattr(self, "blocks"):
            raise AttributeError(f"ShardedMDP is immutable; cannot set {name!r}")
        object.__setattr__(self, name, value)

    def __repr__(self) -> str:
        return (
            f"ShardedMDP(n_states={self.n_states}, n_actions={self.n_actions}, gamma={self.gamma}, "
            f"blocks={len(self.blocks)})"
        )

    def block(self, i: int) -> tuple[sp.csr_array, FloatArray]:
        """Block ``i``: its CSR rows (global column indices) and rewards, validated.

        Raises:
            ValueError: Naming the block, state and action of a malformed row.
        """
        lo, hi = self.blocks[i]
        T_rows, R_rows = self.build_block(lo, hi)
        A = self.n_actions
        T = sp.csr_array(T_rows, dtype=np.float64)
        R = np.asarray(R_rows, dtype=np.float64)
        where = f"build_block({lo}, {hi})"
        if T.shape != ((hi - lo) * A, self.n_states):
            raise ValueError(
                f"{where} returned T rows of shape {T.shape}; expected {((hi - lo) * A, self.n_states)}"
            )
        if R.shape != (hi - lo, A):
            raise ValueError(f"{where} returned rewards of shape {R.shape}; expected {(hi - lo, A)}")
        if not np.isfinite(R).all():
            s = lo + int(np.argwhere(~np.isfinite(R))[0][0])
            raise ValueError(f"{where}: R of state {s} is not finite")
        if T.nnz and (not np.isfinite(T.data).all() or T.data.min() < 0):
            raise ValueError(f"{where}: T has a negative or non-finite probability")
        sums = np.asarray(T.sum(axis=1)).ravel()
        bad = np.flatnonzero(np.abs(sums - 1.0) > _ROW_SUM_TOLERANCE)
        if bad.size:
            s, a = divmod(int(bad[0]), A)
            raise ValueError(f"{where}: T[state {lo + s}, action {a}, :] sums to {sums[bad[0]]:.12g}, not 1")
        T.sort_indices()
        return T, R

    def gather(self) -> Any:
        """The whole model as a :class:`~bellkit.mdp.FiniteMDP` (when it fits in this process's memory)."""
        from bellkit.mdp.model import FiniteMDP

        parts = [self.block(i) for i in range(len(self.blocks))]
        T = sp.csr_array(sp.vstack([t for t, _ in parts], format="csr"))
        R = np.concatenate([r for _, r in parts])
        return FiniteMDP(T, R, self.gamma)


class RandomBlocks:
    """``build_block`` of :meth:`ShardedMDP.random`: rows ``lo..hi`` of ``random_mdp``'s chunks."""

    def __init__(
        self, n_states: int, n_actions: int, n_successors: int, root: np.random.SeedSequence
    ) -> None:
        self.dims = (n_states, n_actions, n_successors)
        self.entropy, self.spawn_key = root.entropy, tuple(root.spawn_key)

    def __call__(self, lo: int, hi: int) -> tuple[sp.csr_array, FloatArray]:
        from bellkit.mdp.examples import RANDOM_CHUNK_STATES, random_chunk

        S, A, k = self.dims
        root = np.random.SeedSequence(self.entropy, spawn_key=self.spawn_key)
        idx_parts, w_parts, r_parts = [], [], []
        for c in range(lo // RANDOM_CHUNK_STATES, (hi - 1) // RANDOM_CHUNK_STATES + 1):
            first = c * RANDOM_CHUNK_STATES
            a, b = max(lo, first) - first, min(hi, first + RANDOM_CHUNK_STATES) - first
            idx, w, r = random_chunk(S, A, k, root, c)
            idx_parts.append(idx[a * A : b * A])
            w_parts.append(w[a * A : b * A])
            r_parts.append(r[a:b])
        rows = (hi - lo) * A
        indptr = np.arange(0, rows * k + 1, k, dtype=np.int64)
        idx_all = np.concatenate(idx_parts).ravel().astype(np.int32 if S < 2**31 else np.int64)
        T = sp.csr_array((np.concatenate(w_parts).ravel(), idx_all, indptr), shape=(rows, S))
        return T, np.concatenate(r_parts)


def _block_bounds(n_states: int, blocks: int | Sequence[int]) -> tuple[tuple[int, int], ...]:
    if isinstance(blocks, bool) or not isinstance(blocks, (int, np.integer, Sequence, np.ndarray)):
        raise ValueError(
            f"blocks must be a number of blocks or boundaries [0, ..., {n_states}], got {blocks!r}"
        )
    if isinstance(blocks, (int, np.integer)):
        if not 1 <= blocks <= n_states:
            raise ValueError(
                f"blocks must be an integer in 1..{n_states} or boundaries [0, ..., {n_states}], got {blocks}"
            )
        edges = np.linspace(0, n_states, int(blocks) + 1).round().astype(np.int64)
    else:
        given = [int(b) for b in blocks]
        edges = np.asarray(given, dtype=np.int64)
        if edges.size < 2 or edges[0] != 0 or edges[-1] != n_states or (np.diff(edges) <= 0).any():
            raise ValueError(
                f"block boundaries must rise strictly from 0 to n_states = {n_states}, got {given}"
            )
    return tuple((int(a), int(b)) for a, b in itertools.pairwise(edges))


class BlockWorker:
    """A Ray actor's state: some blocks of a :class:`ShardedMDP`, built here, and the sweep on them."""

    def __init__(self, model: ShardedMDP, block_ids: list[int], threads: int) -> None:
        import numba

        numba.set_num_threads(max(1, min(threads, int(numba.config.NUMBA_NUM_THREADS))))  # type: ignore[attr-defined]
        self.gamma, self.A = model.gamma, model.n_actions
        self.parts = []
        for i in block_ids:
            T, R = model.block(i)
            self.parts.append((model.blocks[i], T, np.ascontiguousarray(R.ravel())))

    def nnz(self) -> int:
        """Stored probabilities held by this worker."""
        return int(sum(T.nnz for _, T, _ in self.parts))

    def sweep(self, V: FloatArray) -> list[tuple[int, FloatArray]]:
        """``(lo, (L V)[lo:hi])`` for each block held."""
        from bellkit.planning._kernels import bellman_max_csr

        out = []
        empty = np.zeros(0)
        for (lo, hi), T, R_flat in self.parts:
            block = np.empty(hi - lo)
            no_terminal = np.zeros(hi - lo, dtype=bool)
            bellman_max_csr(
                T.indptr, T.indices, T.data, R_flat, self.gamma, V, no_terminal, self.A, block, empty, 0.0
            )
            out.append((lo, block))
        return out

    def q(self, V: FloatArray) -> list[tuple[int, FloatArray]]:
        """``(lo, Q[lo:hi])`` with ``Q = R + gamma T V``, for each block held."""
        return [
            (lo, (R_flat + self.gamma * (T @ V)).reshape(hi - lo, self.A))
            for (lo, hi), T, R_flat in self.parts
        ]


def ray_value_iteration(
    model: ShardedMDP | FiniteMDP,
    tol: float = 1e-6,
    max_iterations: int = 100_000,
    stopping: Stopping = "span",
    workers: int | None = None,
    address: str | None = None,
    callback: Callable[[int, float], None] | None = None,
) -> Solution:
    """Value iteration of a :class:`ShardedMDP` on Ray actors (see :func:`~bellkit.value_iteration`).

    Args:
        model: The sharded model (a :class:`~bellkit.mdp.FiniteMDP` is split into ``workers`` blocks).
        tol: Requested accuracy of ``V`` in the sup norm.
        max_iterations: Sweep limit.
        stopping: ``"span"`` or ``"sup"``, as in the local solver.
        workers: Ray actors (default: one per block, at most the cluster's CPUs); blocks are dealt
            to them in turn.
        address: A Ray cluster to join (``None``: the running one, or a new local one for this call).
        callback: Called as ``callback(t, residual)`` after every sweep.

    Returns:
        A :class:`Solution` with ``method="value_iteration"``, certified as the local solver's.

    Raises:
        ImportError: Without Ray installed.
        ValueError: For a bad argument.
    """
    check_args(tol, max_iterations, stopping)
    if not isinstance(model, ShardedMDP):
        model = _shard(model, workers or 2)
    workers = check_count("workers", workers, none=True)
    from bellkit._ray import ray_session

    with ray_session(address, workers) as ray:
        n_workers = workers or max(1, min(len(model.blocks), int(ray.cluster_resources().get("CPU", 1))))
        threads = max(1, (os.cpu_count() or 1) // n_workers) if address is None else 1
        actor: Any = ray.remote(num_cpus=1)(BlockWorker)
        deal = [list(range(len(model.blocks)))[w::n_workers] for w in range(n_workers)]
        actors = [actor.remote(model, ids, threads) for ids in deal if ids]
        ray.get([a.nnz.remote() for a in actors])  # built before the clock of the first sweep

        def gather(method: str, V: FloatArray, shape: tuple[int, ...]) -> FloatArray:
            ref = ray.put(V)  # one broadcast per sweep through the object store
            out = np.empty(shape)
            for parts in ray.get([getattr(a, method).remote(ref) for a in actors]):
                for lo, values in parts:
                    out[lo : lo + len(values)] = values
            return out

        S, gamma = model.n_states, model.gamma

        def step(V: FloatArray) -> tuple[FloatArray, FloatArray]:
            V_next = gather("sweep", V, (S,))
            return V_next, V_next - V

        it = certified_iteration(step, np.zeros(S), gamma, tol, max_iterations, stopping, callback)
        terminal = np.zeros(S, dtype=bool)
        V_cert = it.certified(terminal)
        Q = gather("q", V_cert, (S, model.n_actions))
        args = (V_cert, it.bound, it.iterations, it.converged, it.residuals, it.rule, "value_iteration", None)
        return certified_solution(gamma, terminal, Q, *args)


def _shard(mdp: FiniteMDP, blocks: int) -> ShardedMDP:
    """A local :class:`~bellkit.mdp.FiniteMDP` as a sharded model (its rows shipped to the workers)."""
    if mdp.terminal.any() or mdp.allowed is not None or mdp.uniform is not None:
        raise ValueError(
            "backend='ray' takes models without terminal states, action masks or uniform parts; "
            "make terminal states absorbing (a self-loop with reward 0) or solve locally"
        )
    return ShardedMDP(
        mdp.n_states, mdp.n_actions, mdp.gamma, _RowsOf(mdp.csr(), mdp.R), min(blocks, mdp.n_states)
    )


class _RowsOf:
    """``build_block`` that slices an existing model's arrays."""

    def __init__(self, T: Any, R: FloatArray) -> None:
        self.T, self.R, self.A = T, R, R.shape[1]

    def __call__(self, lo: int, hi: int) -> tuple[Any, FloatArray]:
        return self.T[lo * self.A : hi * self.A], self.R[lo:hi]
