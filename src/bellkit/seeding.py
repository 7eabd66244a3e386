"""Seeds, derived one way everywhere: every entry point is reproducible from any accepted seed.

An entry point takes a :data:`~bellkit._types.Seed`: a non-negative int (``numpy`` integers
included), a ``numpy.random.SeedSequence``, a ``numpy.random.Generator`` or ``None`` (fresh
entropy). :func:`seed_sequence` turns any of them into the root ``SeedSequence``; runs and streams
are its spawned children. A Generator contributes one draw, so the same Generator state gives the
same runs. A SeedSequence is copied, never spawned from, so passing the same one twice gives the
same numbers twice (as ``numpy.random.default_rng`` does).

Where a run needs one integer (a JAX key, a Gymnasium reset), :func:`int_seed` gives it: an int is
used as it is, any other form is reduced to one through :func:`seed_sequence`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bellkit._types import Seed

__all__ = [
    "SeedError",
    "children",
    "int_seed",
    "make_rng",
    "seed_count",
    "seed_list",
    "seed_sequence",
    "spawn_seeds",
]


class SeedError(TypeError, ValueError):
    """A seed of the wrong type: a ``TypeError``, and a ``ValueError`` as well.

    So every surface (the CLI's one-line errors, sweep files, the explorer) reports it as bad input,
    not as a bug.
    """


def seed_sequence(seed: Seed) -> np.random.SeedSequence:
    """The root ``SeedSequence`` of ``seed``.

    Raises:
        ValueError: For a negative integer.
        TypeError: For any other type (floats, strings and bools are refused, not coerced).
    """
    if isinstance(seed, np.random.SeedSequence):
        # A copy with its spawn counter at 0: spawning never changes the caller's object.
        return np.random.SeedSequence(seed.entropy, spawn_key=seed.spawn_key, pool_size=seed.pool_size)
    if isinstance(seed, np.random.Generator):
        return np.random.SeedSequence(int(seed.integers(0, 2**63)))
    if seed is None:
        return np.random.SeedSequence()
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        if seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        return np.random.SeedSequence(int(seed))
    raise SeedError(f"seed must be a non-negative int, a Generator, a SeedSequence or None, got {seed!r}")


def make_rng(seed: Seed) -> np.random.Generator:
    """A ``numpy.random.Generator``: a Generator is returned as is, anything else seeds a new one.

    Raises:
        ValueError: For a negative integer.
        TypeError: For a seed of another type.
    """
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed_sequence(seed))


def children(seed: Seed, n: int) -> list[np.random.SeedSequence]:
    """The first ``n`` children of ``seed_sequence(seed)``: child ``i`` does not depend on ``n``.

    Raises:
        ValueError: For ``n < 1``, ``n`` over :data:`MAX_SEEDS`, or a negative integer seed.
        TypeError: For a seed of another type.
    """
    return seed_sequence(seed).spawn(_count(n))


def int_seed(seed: Seed, bits: int = 32) -> int:
    """One integer seed below ``2**bits``: an int as it is, any other form drawn from its SeedSequence.

    Raises:
        ValueError: For a negative integer or one of ``2**bits`` or more.
        TypeError: For a seed of another type.
    """
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        seed_sequence(seed)  # the same checks as everywhere
        if seed >= 2**bits:
            raise ValueError(f"seed must be a non-negative integer below 2**{bits}, got {seed}")
        return int(seed)
    state = seed_sequence(seed).generate_state(1, np.uint64)[0]
    return int(state >> np.uint64(64 - bits))


def spawn_seeds(seed: Seed, n: int, bits: int = 64) -> list[int]:
    """``n`` integer seeds, one per run, from the children of ``seed_sequence(seed)``.

    Args:
        seed: The entry seed.
        n: How many runs.
        bits: 64, 63 where the seeds go into SQLite (signed 64-bit integers), or 32 for JAX keys.

    Raises:
        ValueError: For ``n < 1``, ``n`` over :data:`MAX_SEEDS`, or ``bits`` not 32, 63 or 64.
    """
    if bits not in (32, 63, 64):
        raise ValueError(f"bits must be 32, 63 or 64, got {bits!r}")
    shift = np.uint64(64 - bits)
    return [int(c.generate_state(1, np.uint64)[0] >> shift) for c in children(seed, n)]


def seed_count(seeds: Any) -> int:
    """How many runs ``seeds`` asks for: a count, or the length of a list of seeds (checked).

    The one reading of every entry point's ``seeds``: an int ``n`` is ``n`` runs whose seeds are
    spawned from ``seed`` (:func:`seed_list`); a list, tuple, range or integer array names the
    seeds themselves.

    Raises:
        ValueError: For a count that is not a positive integer (at most :data:`MAX_SEEDS`), an empty
            list, or anything else (a string, a float, a bool).
    """
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        return _count(int(seeds))
    if isinstance(seeds, (list, tuple, range, np.ndarray)) and len(seeds) > 0:
        return len(seeds)
    raise ValueError(
        f"seeds must be a positive integer (how many runs, spawned from seed) or a non-empty list "
        f"of seeds, got {seeds!r}"
    )


def seed_list(seeds: Any, seed: Seed = None, bits: int = 64) -> list[int]:
    """The integer seed of each run: ``n`` spawned from ``seed`` for a count, or the listed ones.

    Run ``i`` of a count uses the ``i``-th child of ``seed_sequence(seed)`` (so it does not depend
    on how many run beside it); a listed seed is used as it is (an int) or reduced to one
    (:func:`int_seed`), and ``seed`` is not read.

    Args:
        seeds: A count or a list of seeds (see :func:`seed_count`).
        seed: The entry seed a count spawns from.
        bits: 64, 63 where the seeds go into SQLite, 32 for JAX keys.

    Raises:
        ValueError: As :func:`seed_count`, or for a listed seed outside ``[0, 2**bits)``.
    """
    n = seed_count(seeds)
    if isinstance(seeds, (int, np.integer)):
        return spawn_seeds(seed, n, bits=bits)
    return [int_seed(s.item() if isinstance(s, np.generic) else s, bits=bits) for s in seeds]


MAX_SEEDS = 1_000_000
"""The most runs one call spawns seeds for (spawning takes about 17 microseconds a child, so ten
million would take minutes before any check of what the runs need could refuse them)."""


def _count(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"the number of seeds must be a positive integer, got {n!r}")
    if n > MAX_SEEDS:
        raise ValueError(f"the number of seeds must be at most {MAX_SEEDS:,} in one call, got {int(n):,}")
    return int(n)
