"""The exploration test beds: RiverSwim (both of the papers' models), SixArms and DeepSea.

Each is built from its source's definition and tested transition by transition against it
(``tests/exploration/test_testbeds.py``); :mod:`bellkit.mdp.examples` lists them with the other
built-in models.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from bellkit._memory import model_bytes, require_memory
from bellkit.mdp.model import FiniteMDP
from bellkit.specs import check_count, check_number

__all__ = ["RIVERSWIM_OSBAND_HORIZON", "deep_sea", "deep_sea_mapping", "riverswim", "six_arms"]

SIX_ARMS_REACH = (1.0, 0.15, 0.10, 0.05, 0.03, 0.01)


SIX_ARMS_PAY = (50.0, 133.0, 300.0, 800.0, 1660.0, 6000.0)


RIVERSWIM_OSBAND_HORIZON = 20


def riverswim(variant: str = "strehl-littman", gamma: float = 0.95) -> FiniteMDP:
    """RiverSwim: a six-state chain whose far end pays well, against a current. Two sources, two models.

    ``variant="strehl-littman"`` (the default) is Strehl and Littman (2008), Figure 1. States
    ``0..5``, actions ``left = 0`` and ``right = 1``. Left moves one state left (left at 0 stays and
    pays 5). Right at 0 stays w.p. 0.7 and moves to 1 w.p. 0.3; at 1..4 it moves back w.p. 0.1,
    stays w.p. 0.6 and on w.p. 0.3; at 5 it moves back w.p. 0.7 and stays w.p. 0.3, and that stay,
    the transition ``(5, right, 5)``, pays 10,000. The start is 0.5/0.5 over states 1 and 2.
    Rewards are paid on the transition, as the source defines them (``transition_rewards``); ``R``
    is their expectation (``R[5, right] = 3000``).

    ``variant="osband"`` is Osband, Russo and Van Roy (2013), from TabulaRL's ``make_riverSwim``:
    episodic with horizon :data:`RIVERSWIM_OSBAND_HORIZON` (20), starting at state 0. Right at 0
    stays w.p. 0.4 and moves on w.p. 0.6; at 1..4 it moves on w.p. 0.35, stays w.p. 0.6 and back
    w.p. 0.05; at 5 it stays w.p. 0.6 and moves back w.p. 0.4. Left at 0 pays 0.005 and right at 5
    pays 1, on the pair.

    Args:
        variant: ``"strehl-littman"`` or ``"osband"``.
        gamma: Discount factor (Strehl and Littman's agents use 0.95; the episodic variant's
            agents plan over the horizon and ignore it).

    Raises:
        ValueError: For another variant.

    References:
        Strehl and Littman, "An analysis of model-based Interval Estimation for Markov Decision
        Processes", JCSS 74(8), 2008. Osband, Russo and Van Roy, "(More) Efficient Reinforcement
        Learning via Posterior Sampling", NeurIPS 2013.
    """
    n = 6
    T = np.zeros((n, 2, n))
    for s in range(n):
        T[s, 0, max(0, s - 1)] = 1.0
    if variant == "strehl-littman":
        T[0, 1, 0], T[0, 1, 1] = 0.7, 0.3
        for s in range(1, n - 1):
            T[s, 1, s - 1], T[s, 1, s], T[s, 1, s + 1] = 0.1, 0.6, 0.3
        T[n - 1, 1, n - 2], T[n - 1, 1, n - 1] = 0.7, 0.3
        paid = np.zeros((n, 2, n))
        paid[0, 0, 0] = 5.0
        paid[n - 1, 1, n - 1] = 10_000.0
        R = (T * paid).sum(axis=2)
        initial = np.zeros(n)
        initial[[1, 2]] = 0.5
        return FiniteMDP(T, R, gamma, actions=["left", "right"], initial=initial, transition_rewards=paid)
    if variant == "osband":
        T[0, 1, 0], T[0, 1, 1] = 0.4, 0.6
        for s in range(1, n - 1):
            T[s, 1, s + 1], T[s, 1, s], T[s, 1, s - 1] = 0.35, 0.6, 0.05
        T[n - 1, 1, n - 1], T[n - 1, 1, n - 2] = 0.6, 0.4
        R = np.zeros((n, 2))
        R[0, 0], R[n - 1, 1] = 0.005, 1.0
        return FiniteMDP(T, R, gamma, actions=["left", "right"], initial=np.eye(n)[0])
    raise ValueError(f"riverswim variant must be 'strehl-littman' or 'osband', got {variant!r}")


def six_arms(gamma: float = 0.95) -> FiniteMDP:
    """Strehl and Littman's SixArms: a hub (state 0) and six arms (states 1..6), six actions.

    From the hub, action ``a`` reaches arm ``a + 1`` with probability 1, 0.15, 0.10, 0.05, 0.03 or
    0.01 (:data:`SIX_ARMS_REACH`) and otherwise stays at the hub; the hub pays nothing. In arm
    ``i >= 2`` action ``i - 1`` stays there and pays 50, 133, 300, 800, 1660 or 6000
    (:data:`SIX_ARMS_PAY`) per step, every other action returns to the hub and pays 0. Arm 1 is the
    source's exception: actions 0, 1, 2, 3 and 5 all stay and pay 50, action 4 returns. The start
    is the hub.

    References:
        Strehl and Littman (2008), Figure 1; the transition table as in public reproductions
        (``p[1, {0,1,2,3,5}, 1] = 1``, ``p[1, 4, 0] = 1``).
    """
    S, A = 7, 6
    T = np.zeros((S, A, S))
    R = np.zeros((S, A))
    for a in range(A):
        T[0, a, a + 1] = SIX_ARMS_REACH[a]
        T[0, a, 0] += 1.0 - SIX_ARMS_REACH[a]
    for arm in range(1, S):
        stays = [0, 1, 2, 3, 5] if arm == 1 else [arm - 1]
        for a in range(A):
            if a in stays:
                T[arm, a, arm] = 1.0
                R[arm, a] = SIX_ARMS_PAY[arm - 1]
            else:
                T[arm, a, 0] = 1.0
    return FiniteMDP(T, R, gamma, initial=np.eye(S)[0])


def deep_sea_mapping(size: int, seed: int | None) -> np.ndarray:
    """Bsuite's per-cell action mapping: the action that is "right" in each cell, ``(size, size)``.

    ``seed`` ``None`` is action 1 everywhere; an int is ``RandomState(seed).binomial(1, 0.5, [N, N])``,
    bsuite's draw (``deep_sea.DeepSea(mapping_seed=seed)``).
    """
    if seed is None:
        return np.ones((size, size), dtype=np.int64)
    return np.random.RandomState(seed).binomial(1, 0.5, [size, size]).astype(np.int64)


def deep_sea(
    n: int, seed: int | None = None, move_cost: float = 0.01, *, mapping: np.ndarray | None = None
) -> FiniteMDP:
    """Bsuite's DeepSea(N): an ``n x n`` staircase down which only always going right pays.

    States ``row * n + col`` for the cells and one terminal state ``n * n`` after the last row.
    The agent starts at ``(0, 0)``; every step moves one row down and one column right
    (``right``) or left (``left``, clipped at column 0; right is clipped at ``n - 1``).
    ``right`` costs ``move_cost / n``; ``right`` in the last column (reachable only on the last
    row) also pays 1. The episode ends after ``n`` steps. Deterministic, as bsuite's default.

    Args:
        n: The side ``N``, at least 1.
        seed: ``None``: action 1 is ``right`` everywhere. An int: bsuite's per-cell action mapping
            drawn with ``np.random.RandomState(seed).binomial(1, 0.5, [n, n])`` (``right`` is the
            action equal to the cell's draw), as ``bsuite.environments.deep_sea.DeepSea(mapping_seed=seed)``.
        move_cost: bsuite's unscaled move cost.
        mapping: The per-cell mapping itself, ``(n, n)`` of 0 and 1 (instead of ``seed``): the
            action that is ``right`` in each cell, as a JAX DeepSea run drew it.

    References:
        Osband et al., "Behaviour Suite for Reinforcement Learning", ICLR 2020;
        ``bsuite/environments/deep_sea.py``.
    """
    n = check_count("n", n)
    move_cost = check_number("move_cost", move_cost, finite=True)
    S, A = n * n + 1, 2
    require_memory(8 * model_bytes(S, A, S * A), f"deep_sea({n})")
    if mapping is not None:
        if seed is not None:
            raise ValueError("give deep_sea either seed or mapping, not both")
        mapping = np.asarray(mapping)
        if mapping.shape != (n, n) or not np.isin(mapping, (0, 1)).all():
            raise ValueError(f"mapping must be an ({n}, {n}) array of 0 and 1, got shape {mapping.shape}")
        mapping = mapping.astype(np.int64)
    else:
        mapping = deep_sea_mapping(n, None if seed is None else check_count("seed", seed, low=0))
    end = n * n
    r, c = np.divmod(np.arange(end), n)
    right = np.arange(A)[None, :] == mapping.ravel()[:, None]  # (cells, actions)
    c2 = np.where(right, np.minimum(c + 1, n - 1)[:, None], np.maximum(c - 1, 0)[:, None])
    nxt = np.where((r == n - 1)[:, None], end, (r + 1)[:, None] * n + c2)
    R = np.zeros((S, A))
    R[:end] = np.where(right, -move_cost / n + (c == n - 1)[:, None].astype(np.float64), 0.0)
    cols = np.concatenate([nxt.ravel(), np.full(A, end)])
    T = sp.csr_array((np.ones(S * A), (np.arange(S * A), cols)), shape=(S * A, S))
    labels = [(int(i), int(j)) for i, j in zip(r, c, strict=True)] + ["end"]
    initial = np.zeros(S)
    initial[0] = 1.0
    return FiniteMDP(T, R, 1.0, states=labels, terminal=[end], initial=initial)
