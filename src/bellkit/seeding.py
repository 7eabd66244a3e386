"""Seeds, derived one way everywhere: every entry point is reproducible from any accepted seed.

An entry point takes a :data:`~bellkit._types.Seed`: a non-negative int (``numpy`` integers
included), a ``numpy.random.SeedSequence``, a ``numpy.random.Generator`` or ``None`` (fresh
entropy). :func:`seed_sequence` turns any of them into the root ``SeedSequence``; runs and streams
are its spawned children. A Generator contributes one draw, so the same Generator state gives the
same runs.
"""

from __future__ import annotations

import numpy as np

from bellkit._types import Seed

__all__ = ["make_rng", "seed_sequence", "spawn_seeds"]


def seed_sequence(seed: Seed) -> np.random.SeedSequence:
    """The root ``SeedSequence`` of ``seed``.

    Raises:
        ValueError: For a negative integer.
        TypeError: For any other type (floats, strings and bools are refused, not coerced).
    """
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, np.random.Generator):
        return np.random.SeedSequence(int(seed.integers(0, 2**63)))
    if seed is None:
        return np.random.SeedSequence()
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        if seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        return np.random.SeedSequence(int(seed))
    raise TypeError(f"seed must be a non-negative int, a Generator, a SeedSequence or None, got {seed!r}")


def make_rng(seed: Seed) -> np.random.Generator:
    """A ``numpy.random.Generator``: a Generator is returned as is, anything else seeds a new one.

    Raises:
        ValueError: For a negative integer.
        TypeError: For a seed of another type.
    """
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed_sequence(seed))


def spawn_seeds(seed: Seed, n: int, bits: int = 64) -> list[int]:
    """``n`` integer seeds, one per run, from the children of ``seed_sequence(seed)``.

    Args:
        seed: The entry seed.
        n: How many runs.
        bits: 64, or 63 where the seeds go into SQLite (signed 64-bit integers).

    Raises:
        ValueError: For ``n < 1`` or ``bits`` not 63 or 64.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"the number of seeds must be a positive integer, got {n!r}")
    if bits not in (63, 64):
        raise ValueError(f"bits must be 63 or 64, got {bits!r}")
    shift = np.uint64(64 - bits)
    return [int(c.generate_state(1, np.uint64)[0] >> shift) for c in seed_sequence(seed).spawn(int(n))]
