"""Compiled KL-UCB indices (numba); ``tests/bandits`` checks them against bisection in numpy."""

from __future__ import annotations

import math

from numba import njit, prange

from bellkit._cache import numba_cache

#: numba's on-disk cache, where a writable folder exists (bellkit._cache).
CACHE = numba_cache()


@njit(cache=CACHE, inline="always")
def _kl(p, q):  # type: ignore[no-untyped-def]
    eps = 1e-15
    p = min(max(p, eps), 1 - eps)
    q = min(max(q, eps), 1 - eps)
    return p * math.log(p / q) + (1 - p) * math.log((1 - p) / (1 - q))


@njit(parallel=True, cache=CACHE)
def klucb_indices(p, n, budget, out):  # type: ignore[no-untyped-def]
    """``out = max {q in [p, 1] : n KL(p, q) <= budget}`` elementwise (``inf`` where ``n == 0``).

    Newton's method in ``z = -log(1 - q)``: there ``f(z) = KL(p, q(z)) - budget / n`` is convex and
    increasing with the bounded slope ``1 - p / q`` (in ``q`` itself the slope blows up near 1), so
    Newton from the right, starting at Pinsker's bound ``q = p + sqrt(d / 2)``, converges
    monotonically in a few steps.
    """
    runs, k = p.shape
    for i in prange(runs):
        for a in range(k):
            m = n[i, a]
            if m <= 0:
                out[i, a] = math.inf
                continue
            pa = min(max(p[i, a], 0.0), 1.0)
            d = budget / m
            hi = min(1.0 - 1e-15, pa + math.sqrt(d / 2.0))
            if _kl(pa, hi) <= d:
                out[i, a] = hi
                continue
            z_lo = -math.log1p(-min(pa, 1.0 - 1e-15))
            z = -math.log1p(-hi)
            for _ in range(60):
                q = -math.expm1(-z)
                f = _kl(pa, q) - d
                if f <= 1e-12:
                    break
                slope = 1.0 - pa / q
                z_new = z - f / slope if slope > 0 else 0.5 * (z + z_lo)
                if z_new <= z_lo:
                    z_new = 0.5 * (z + z_lo)
                if z - z_new < 1e-13 * (1.0 + z):
                    z = z_new
                    break
                z = z_new
            out[i, a] = -math.expm1(-z)
