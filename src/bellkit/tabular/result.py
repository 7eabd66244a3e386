"""What a tabular learner returns: :class:`TabularResult`, for one seed or many."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bellkit._types import FloatArray, IntArray
from bellkit.choice import greedy
from bellkit.tabular.config import TabularConfig

__all__ = ["TabularResult"]


@dataclass(frozen=True, eq=False)
class TabularResult:
    """What a tabular learner produced, for one or many seeds (leading axis ``n_seeds``).

    Attributes:
        config: The configuration used.
        Q_seeds: Learned action values ``(n_seeds, S, A)``.
        episode_returns: Per seed, the undiscounted return of each finished episode.
        episode_lengths: Per seed, the length of each finished episode.
        checkpoints: Steps at which Q was snapshotted ``(n_checkpoints,)``.
        snapshots: Q at each checkpoint ``(n_seeds, n_checkpoints, S, A)``.
        visits: The visit counts ``N(s, a)`` at each checkpoint ``(n_seeds, n_checkpoints, S, A)``.
        q_error: ``||Q_t - Q*||_inf`` at the checkpoints ``(n_seeds, n_checkpoints)`` when the env's
            model is known, else ``None``.
        greedy_value: Exact value of the greedy policy from the initial distribution at the
            checkpoints ``(n_seeds, n_checkpoints)``, when the model is known.
        optimal_value: The optimal value from the initial distribution, when the model is known.
        seeds: The integer seed of each run (spawned from the entry seed).
        backend: ``"python"`` (Gymnasium env.step loop) or ``"numba"`` (compiled, sampling from T).
        seconds: Wall time of the learning loop (compilation excluded).
    """

    config: TabularConfig
    Q_seeds: FloatArray
    episode_returns: tuple[FloatArray, ...]
    episode_lengths: tuple[IntArray, ...]
    checkpoints: IntArray
    snapshots: FloatArray = field(repr=False)
    visits: IntArray = field(repr=False)
    q_error: FloatArray | None
    greedy_value: FloatArray | None
    optimal_value: float | None
    seeds: tuple[int, ...]
    backend: str
    seconds: float

    @property
    def n_seeds(self) -> int:
        """Number of independent runs."""
        return int(self.Q_seeds.shape[0])

    @property
    def Q(self) -> FloatArray:
        """``(S, A)`` for one seed, ``(n_seeds, S, A)`` for many."""
        return self.Q_seeds[0] if self.n_seeds == 1 else self.Q_seeds

    @property
    def policy(self) -> IntArray:
        """Greedy policy ``(S,)`` (or ``(n_seeds, S)``), ties (within round-off) to the lowest index."""
        pol: IntArray = greedy(self.Q_seeds)
        return pol[0] if self.n_seeds == 1 else pol

    @property
    def returns(self) -> FloatArray | tuple[FloatArray, ...]:
        """Episode returns: an array for one seed, a tuple of arrays for many."""
        return self.episode_returns[0] if self.n_seeds == 1 else self.episode_returns

    @property
    def steps_per_second(self) -> float:
        """Environment steps per second over all seeds."""
        return self.config.steps * self.n_seeds / self.seconds if self.seconds > 0 else float("inf")

    def __repr__(self) -> str:
        from bellkit._display import short_repr

        return short_repr(self, ("backend", "seeds", "Q_seeds", "checkpoints", "optimal_value", "seconds"))

    def _repr_html_(self) -> str:
        """The notebook view: what ran, the last returns, the error to ``Q*``, and the greedy policy."""
        from bellkit._display import MAX_ROWS, card, mean_pm, num, table

        last = [r[-100:].mean() if r.size else np.nan for r in self.episode_returns]
        facts = [
            ("algorithm", self.config.algorithm),
            ("steps per seed", num(self.config.steps)),
            ("seeds", num(self.n_seeds)),
            ("backend", self.backend),
            ("seconds", f"{num(self.seconds)} ({num(self.steps_per_second)} steps/s)"),
            ("episodes per seed", mean_pm([r.size for r in self.episode_returns])),
            ("mean return, last 100 episodes", mean_pm(last)),
        ]
        if self.q_error is not None:
            facts.append(("||Q - Q*|| at the end", mean_pm(self.q_error[:, -1], support=(0.0, np.inf))))
        if self.greedy_value is not None and self.optimal_value is not None:
            final = self.greedy_value[:, -1]  # no policy is worth more than the optimal one
            best = max(self.optimal_value, float(np.nanmax(final, initial=self.optimal_value)))
            facts.append(
                (
                    "greedy policy's value",
                    f"{mean_pm(final, support=(-np.inf, best))} (optimal {num(self.optimal_value)})",
                )
            )
        Q = self.Q_seeds[0]
        policy = greedy(Q)
        rows = [
            [num(s), *(num(q) for q in Q[s]), num(int(policy[s]))] for s in range(min(Q.shape[0], MAX_ROWS))
        ]
        header = ["state", *(f"Q(s, {a})" for a in range(Q.shape[1])), "greedy"]
        caption = "Q and the greedy policy" + (" (the first seed)" if self.n_seeds > 1 else "")
        parts = [table(header, rows, caption, total=Q.shape[0])] if Q.shape[1] <= 8 else []
        return card("TabularResult", facts, *parts)
