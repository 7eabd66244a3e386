"""The compiled Bellman sweep with and without reassociation (why ``_kernels.py`` is scalar code).

``fastmath={"reassoc", "nsz"}`` lets LLVM vectorise each row's sum with gather instructions. Whether
that is faster depends on the host's gather throughput: this script compiles the sweep both ways
in one process, times them on ``random_mdp(S, 4, 10)`` (median of 7) with 1 and 2 threads, and
prints the ratio. Usage: ``python benchmarks/sweep_kernel.py [S]``.
"""

from __future__ import annotations

import platform
import sys
import time

import numba
import numpy as np
from numba import njit, prange

import bellkit as bk


def make(fastmath: object):
    @njit(parallel=True, nogil=True, fastmath=fastmath)
    def sweep(indptr, indices, data, R_flat, gamma, V, n_actions, out):
        for s in prange(out.shape[0]):
            best = -np.inf
            for a in range(n_actions):
                row = s * n_actions + a
                acc = 0.0
                for k in range(indptr[row], indptr[row + 1]):
                    acc += data[k] * V[indices[k]]
                q = R_flat[row] + gamma * acc
                if q > best:
                    best = q
            out[s] = best

    return sweep


def main() -> None:
    S = int(sys.argv[1]) if len(sys.argv) > 1 else 10**6
    mdp = bk.examples.random_mdp(S, 4, 10, seed=0)
    T = mdp.csr()
    R = np.ascontiguousarray(mdp.R.ravel())
    V = np.random.default_rng(0).random(S)
    out = np.empty(S)
    print(f"S = {S:,}, {platform.processor() or platform.machine()}, numba {numba.__version__}")
    times = {}
    for name, fm in (("reassoc (vectorised gathers)", {"reassoc", "nsz"}), ("scalar (bellkit)", False)):
        kernel = make(fm)
        args = (T.indptr, T.indices, T.data, R, 0.9, V, 4, out)
        kernel(*args)
        for threads in (1, 2):
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            ts = []
            for _ in range(7):
                t = time.perf_counter()
                kernel(*args)
                ts.append(time.perf_counter() - t)
            times[(name, threads)] = float(np.median(ts))
            print(f"{name:30s} threads {threads}: {times[(name, threads)]:.3f} s per sweep")
    for threads in (1, 2):
        ratio = times[("reassoc (vectorised gathers)", threads)] / times[("scalar (bellkit)", threads)]
        print(f"threads {threads}: reassoc / scalar = {ratio:.2f}")


if __name__ == "__main__":
    main()
