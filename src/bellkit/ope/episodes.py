"""Logged MDP episodes: sampling them from a model, grouping them for the estimators, the truth.

:func:`sample_episodes` rolls out a policy on a :class:`FiniteMDP` for many episodes at once,
recording the behaviour's probabilities; :class:`Episodes` pads them to ``(n, H)`` arrays with
the importance ratios; :func:`true_value` is the exact answer the estimators of
:mod:`bellkit.ope.mdp` are scored against.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bellkit._types import FloatArray, IntArray, Seed
from bellkit.choice import sample_rows
from bellkit.estimation.transitions import Transitions, episode_runs
from bellkit.mdp.model import FiniteMDP
from bellkit.ope.action_values import model_q
from bellkit.seeding import make_rng
from bellkit.specs import check_count

__all__ = ["Episodes", "policy_matrix", "sample_episodes", "true_value"]


def policy_matrix(policy: Any, n_states: int, n_actions: int, what: str = "policy") -> FloatArray:
    """``(S, A)`` probabilities from a deterministic ``(S,)`` policy or a stochastic ``(S, A)`` one.

    Raises:
        ValueError: Naming the first bad state, for an action out of range or a row that is not a
            distribution, or for another shape.
    """
    arr = np.asarray(policy)
    if arr.shape == (n_states,) and np.issubdtype(arr.dtype, np.integer):
        bad = np.flatnonzero((arr < 0) | (arr >= n_actions))
        if bad.size:
            raise ValueError(f"{what}[{int(bad[0])}] = {arr[bad[0]]} is not an action in 0..{n_actions - 1}")
        return np.asarray(np.eye(n_actions)[arr])
    if arr.shape == (n_states, n_actions):
        p = np.asarray(arr, dtype=np.float64)
        ok = np.isfinite(p).all(axis=1) & (p.min(axis=1) >= 0) & (np.abs(p.sum(axis=1) - 1) <= 1e-8)
        if not ok.all():
            raise ValueError(f"{what} row {int(np.argmin(ok))} is not a probability distribution")
        return p
    raise ValueError(
        f"{what} must be ({n_states},) actions or ({n_states}, {n_actions}) probabilities, "
        f"got shape {arr.shape}"
    )


def sample_episodes(
    mdp: FiniteMDP, policy: Any, n_episodes: int, horizon: int, seed: Seed = None
) -> Transitions:
    """Roll out ``policy`` for ``n_episodes`` episodes of at most ``horizon`` steps, all at once.

    Episodes start from ``mdp.initial`` and end on entering a terminal state (``terminated``) or
    after ``horizon`` steps (``truncated``). Each transition records the behaviour's probability
    of the action taken (``propensity``) and the model's expected reward ``R(s, a)`` (a
    :class:`FiniteMDP` keeps no reward per next state: on FrozenLake's model a step beside the
    goal earns 1/3 whether or not it arrives, so a value fitted to such episodes may exceed 1).

    Returns:
        :class:`Transitions` with episode ids ``0..n_episodes-1``, episode by episode.
    """
    S, A = mdp.n_states, mdp.n_actions
    pi = policy_matrix(policy, S, A)
    n = check_count("n_episodes", n_episodes)
    H = check_count("horizon", horizon)
    from bellkit._memory import require_memory

    # at most n H transitions: 8 columns of 8 bytes, and the sort's copies
    require_memory(n * H * 8 * 8 * 3, f"sampling {n} episodes of up to {H} steps")
    rng = make_rng(seed)
    T = mdp.csr()
    cum = np.cumsum(T.data)
    entry_r = mdp.entry_rewards() if mdp.transition_rewards is not None else None
    R = mdp.R.reshape(-1)
    terminal = mdp.terminal
    s = sample_rows(np.broadcast_to(mdp.initial, (n, S)), rng)
    cols: dict[str, list[IntArray | FloatArray]] = {
        k: [] for k in ("s", "a", "r", "s2", "ep", "p", "term", "t")
    }
    alive = ~terminal[s]
    for t in range(H):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        st = s[idx]
        a = sample_rows(pi[st], rng)
        row = st * A + a
        lo, hi = T.indptr[row], T.indptr[row + 1]
        base = np.where(lo > 0, cum[np.maximum(lo - 1, 0)], 0.0)
        mass = np.where(hi > lo, cum[np.maximum(hi - 1, 0)] - base, 0.0)
        u = rng.random(idx.size)
        explicit = u < mass
        k = np.clip(np.searchsorted(cum, base + u, side="right"), lo, np.maximum(hi - 1, lo))
        k = np.minimum(k, max(T.data.size - 1, 0))
        s2 = np.where(explicit, T.indices[k], rng.integers(0, S, idx.size))
        r = entry_r[k] if entry_r is not None else R[row]
        term = terminal[s2]
        for key, v in (
            ("s", st),
            ("a", a),
            ("r", r),
            ("s2", s2),
            ("ep", idx),
            ("p", pi[st, a]),
            ("term", term),
        ):
            cols[key].append(v)
        cols["t"].append(np.full(idx.size, t))
        s[idx] = s2
        alive[idx] = ~term
    if not cols["s"]:
        return Transitions.empty()
    c: dict[str, Any] = {k: np.concatenate(v) for k, v in cols.items()}
    order = np.lexsort((c["t"], c["ep"]))
    truncated = (c["t"] == H - 1) & ~c["term"]
    return Transitions(
        c["s"][order],
        c["a"][order],
        c["r"][order],
        c["s2"][order],
        c["term"][order],
        truncated[order],
        c["ep"][order],
        c["p"][order],
    )


def true_value(mdp: FiniteMDP, policy: Any, horizon: int | None = None) -> float:
    """The exact value of ``policy`` from ``mdp.initial``: ``evaluate_policy``, or ``H`` backups.

    With ``horizon=H`` it is ``sum_{t<H} gamma^t E[r_t]``, by ``H`` exact Bellman backups from 0.
    """
    pi = policy_matrix(policy, mdp.n_states, mdp.n_actions)
    if horizon is None:
        from bellkit.planning.evaluation import evaluate_policy

        return float(mdp.initial @ evaluate_policy(mdp, pi))
    Qs = model_q(mdp, pi, horizon, keep=1)
    return float(mdp.initial @ (pi * Qs[0]).sum(axis=1))


@dataclass(frozen=True)
class Episodes:
    """Logged episodes as padded ``(n, H)`` arrays (steps past an episode's end: mask False)."""

    s: IntArray
    a: IntArray
    r: FloatArray
    mask: Any
    rho: FloatArray
    """``pi(a_t|s_t) / mu(a_t|s_t)``, 1 on padding."""

    @classmethod
    def from_transitions(
        cls, data: Transitions, pi: FloatArray, mu: FloatArray | None, horizon: int | None
    ) -> Episodes:
        """Group by episode id (rows of an episode in order), cut at ``horizon``.

        Raises:
            ValueError: Without episode ids, without the behaviour's probabilities, or for an
                action the behaviour never takes.
        """
        if data.episode is None:
            raise ValueError("off-policy evaluation of an MDP needs episode ids (bk.collect records them)")
        if len(data) == 0:
            raise ValueError("no transitions to evaluate on")
        ep = data.episode
        if np.any(np.diff(ep) < 0) and not _grouped(ep):
            raise ValueError("the rows of each episode must be contiguous")
        starts, lengths = episode_runs(ep)
        n = starts.size
        # padded to the longest episode kept (never to a horizon longer than every episode)
        H = int(lengths.max()) if horizon is None else min(horizon, int(lengths.max()))
        pos = np.arange(ep.size) - np.repeat(starts, lengths)
        epi = np.repeat(np.arange(n), lengths)
        keep = pos < H
        if mu is not None:
            mu_taken = mu[data.s, data.a]
        elif data.propensity is not None:
            mu_taken = data.propensity
        else:
            raise ValueError("give behavior (S, A) probabilities, or transitions with a propensity column")
        bad = np.flatnonzero(mu_taken <= 0)
        if bad.size:
            row = int(bad[0])
            raise ValueError(
                f"row {row}: the behaviour takes a = {data.a[row]} in s = {data.s[row]} with probability 0"
            )
        shape = (n, H)
        s = np.zeros(shape, dtype=np.int64)
        a = np.zeros(shape, dtype=np.int64)
        r = np.zeros(shape)
        mask = np.zeros(shape, dtype=bool)
        rho = np.ones(shape)
        i, t = epi[keep], pos[keep]
        s[i, t], a[i, t], r[i, t], mask[i, t] = data.s[keep], data.a[keep], data.r[keep], True
        rho[i, t] = pi[data.s[keep], data.a[keep]] / mu_taken[keep]
        return cls(s, a, r, mask, rho)

    @property
    def horizon(self) -> int:
        """Padded length ``H``."""
        return int(self.s.shape[1])

    def take(self, rows: IntArray) -> Episodes:
        """The episodes ``rows`` (repeats allowed), in that order."""
        return Episodes(self.s[rows], self.a[rows], self.r[rows], self.mask[rows], self.rho[rows])


def _grouped(ep: IntArray) -> bool:
    """Whether equal ids are contiguous (ids need not be sorted)."""
    starts = np.r_[True, ep[1:] != ep[:-1]]
    return bool(np.unique(ep[starts]).size == int(starts.sum()))


def cut_episodes(data: Transitions, horizon: int) -> Transitions:
    """The first ``horizon`` transitions of each episode."""
    assert data.episode is not None
    starts, lengths = episode_runs(data.episode)
    pos = np.arange(len(data)) - np.repeat(starts, lengths)
    return data[pos < horizon]
