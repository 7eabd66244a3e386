"""What ``DQN.learn`` does besides learning: progress, evaluation, logs, checkpoints, callbacks.

Each is a hook with ``after_step(agent, info)`` (returning ``False`` stops the run) and
``close()``; :func:`make_hooks` builds the ones the options ask for, in the order they run after a
step: progress bar, evaluation, log row, checkpoint, the user's callback.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from bellkit._interrupt import keep
from bellkit.deep.monitor import Monitor
from bellkit.specs import check_number

if TYPE_CHECKING:
    from bellkit.deep.agent import DQN


@dataclass(frozen=True)
class StepInfo:
    """What a ``learn`` callback sees after each call of ``env.step``.

    Attributes:
        env_steps: Environment steps so far (summed over the vector envs).
        episode_returns: Returns of the episodes that ended at this step.
        loss: Mean loss of the training phase run at this step, or NaN if none ran.
        epsilon: Exploration rate used for the next actions.
    """

    env_steps: int
    episode_returns: tuple[float, ...]
    loss: float
    epsilon: float


Callback = Callable[["DQN", StepInfo], bool | None]


class Hook(Protocol):
    """Something ``learn`` runs after every step."""

    def after_step(self, agent: DQN, info: StepInfo) -> bool:
        """Act on the step; ``False`` stops the run."""
        ...

    def close(self) -> None:
        """Release what the hook holds (files, the terminal)."""
        ...


@dataclass
class RunStats:
    """Figures several hooks show: recent returns, the last loss, the last evaluation, the rate."""

    start_steps: int
    recent: deque[float] = field(default_factory=lambda: deque(maxlen=20))
    last_loss: float = math.nan
    evaluated: tuple[float, float] = (math.nan, math.nan)
    start_time: float = field(default_factory=time.perf_counter)

    def record(self, info: StepInfo) -> None:
        """Take in a step's episodes and loss; forget the previous step's evaluation."""
        self.recent.extend(info.episode_returns)
        if not math.isnan(info.loss):
            self.last_loss = info.loss
        self.evaluated = (math.nan, math.nan)

    @property
    def recent_return(self) -> float:
        """Mean return of the last 20 episodes (NaN before the first ends)."""
        return float(np.mean(self.recent)) if self.recent else math.nan


def _every(env_steps: int, interval: int, num_envs: int) -> bool:
    """Whether the vector step that reached ``env_steps`` crossed a multiple of ``interval``."""
    return env_steps % interval < num_envs


class ProgressHook:
    """A rich progress bar on stderr: steps/s, recent return, loss, epsilon."""

    def __init__(self, stats: RunStats, total: int, done: int) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

        from bellkit._progress import progress_bar

        self._stats = stats
        self._progress = progress_bar(
            TextColumn("DQN"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]:>7.0f} steps/s  return {task.fields[ret]:>7.1f}"),
            TextColumn("loss {task.fields[loss]:.3g}  eps {task.fields[eps]:.3f}"),
            TimeRemainingColumn(),
            transient=False,
        )
        self._task = self._progress.add_task(
            "dqn", total=total, completed=done, rate=0.0, ret=math.nan, loss=math.nan, eps=math.nan
        )
        self._done0 = self._done = done
        self._start = time.perf_counter()
        self._last_draw = 0.0
        self._progress.start()

    def after_step(self, agent: DQN, info: StepInfo) -> bool:
        """Redraw (at most ten times a second)."""
        self._done = info.env_steps
        now = time.perf_counter()
        if now - self._last_draw >= 0.1:
            self._last_draw = now
            rate = (self._done - self._done0) / max(now - self._start, 1e-9)
            s = self._stats
            self._progress.update(
                self._task,
                completed=self._done,
                rate=rate,
                ret=s.recent_return,
                loss=s.last_loss,
                eps=info.epsilon,
            )
        return True

    def close(self) -> None:
        """Draw the final count and give the terminal back."""
        self._progress.update(self._task, completed=self._done)
        self._progress.stop()


class EvaluationHook:
    """Greedy evaluation every ``every`` environment steps, kept in the stats for the log row."""

    def __init__(self, stats: RunStats, env: Any, every: int, episodes: int) -> None:
        self._stats, self._env, self._every, self._episodes = stats, env, every, episodes

    def after_step(self, agent: DQN, info: StepInfo) -> bool:
        """Evaluate when due."""
        if _every(info.env_steps, self._every, agent.config.num_envs):
            rets = agent.evaluate(self._env, self._episodes)
            self._stats.evaluated = (float(rets.mean()), float(rets.std()))
        return True

    def close(self) -> None:
        """Nothing to release."""


class LogHook:
    """A row of ``progress.csv`` (and TensorBoard scalars) every ``interval`` steps and after evaluations."""

    def __init__(
        self, stats: RunStats, log_dir: str | Path, interval: int, tensorboard: bool, append: bool
    ) -> None:
        self._stats, self._interval = stats, interval
        self._monitor = Monitor(log_dir, tensorboard=tensorboard, append=append)

    def after_step(self, agent: DQN, info: StepInfo) -> bool:
        """Write a row when due."""
        s = self._stats
        if _every(info.env_steps, self._interval, agent.config.num_envs) or not math.isnan(s.evaluated[0]):
            elapsed = time.perf_counter() - s.start_time
            self._monitor.write(
                {
                    "step": info.env_steps,
                    "wall_s": elapsed,
                    "episodes": len(agent.episode_returns),
                    "recent_return": s.recent_return,
                    "loss": s.last_loss,
                    "epsilon": info.epsilon,
                    "steps_per_s": (info.env_steps - s.start_steps) / max(elapsed, 1e-9),
                    "eval_return": s.evaluated[0],
                    "eval_std": s.evaluated[1],
                }
            )
        return True

    def close(self) -> None:
        """Flush and close the log files."""
        self._monitor.close()


class CheckpointHook:
    """The whole run saved to ``path`` every ``every`` environment steps (atomically)."""

    def __init__(self, path: str | Path, every: int) -> None:
        self._path, self._every = path, every

    def after_step(self, agent: DQN, info: StepInfo) -> bool:
        """Save when due."""
        if _every(info.env_steps, self._every, agent.config.num_envs):
            agent.save_checkpoint(self._path)
            keep(
                "checkpoint",
                f"the checkpoint {self._path} holds step {info.env_steps:,} (--resume {self._path} goes on)",
            )
        return True

    def close(self) -> None:
        """Nothing to release."""


class CallbackHook:
    """The user's ``callback(agent, info)``; returning ``False`` stops the run."""

    def __init__(self, callback: Callback) -> None:
        self._callback = callback

    def after_step(self, agent: DQN, info: StepInfo) -> bool:
        """Call it."""
        return self._callback(agent, info) is not False

    def close(self) -> None:
        """Nothing to release."""


class Hooks:
    """The hooks of one ``learn`` call, run in order after every step."""

    def __init__(self, stats: RunStats, hooks: list[Hook]) -> None:
        self.stats = stats
        self._hooks = hooks

    def __bool__(self) -> bool:
        return bool(self._hooks)

    def after_step(self, agent: DQN, info: StepInfo) -> bool:
        """Run every hook on the step; ``False`` when one asks to stop (the later ones still run)."""
        self.stats.record(info)
        go_on = True
        for hook in self._hooks:
            go_on = hook.after_step(agent, info) and go_on
        return go_on

    def close(self) -> None:
        """Close every hook."""
        for hook in self._hooks:
            hook.close()


def make_hooks(
    agent: DQN,
    total_steps: int,
    *,
    callback: Callback | None,
    progress: bool,
    log_dir: str | Path | None,
    log_interval: int,
    tensorboard: bool,
    eval_env: Any,
    eval_every: int,
    eval_episodes: int,
    checkpoint: str | Path | None,
    checkpoint_every: int,
) -> Hooks:
    """The hooks ``learn``'s options ask for (see :meth:`bellkit.deep.DQN.learn`).

    Raises:
        ValueError: For a non-positive ``log_interval`` or ``eval_episodes``, a negative
            ``eval_every`` or ``checkpoint_every``, or ``eval_every`` without an env to evaluate on.
    """
    for name, value in (("log_interval", log_interval), ("eval_episodes", eval_episodes)):
        check_number(name, value, low=1, integer=True)
    for name, value in (("eval_every", eval_every), ("checkpoint_every", checkpoint_every)):
        check_number(name, value, low=0, integer=True)
    evaluator = eval_env if eval_env is not None else agent.env_id
    if eval_every and evaluator is None:
        raise ValueError("eval_every needs eval_env (the training env has no id to copy)")
    done = agent.env_steps
    stats = RunStats(start_steps=done, recent=deque(agent.episode_returns[-20:], maxlen=20))
    hooks: list[Hook] = []
    if progress:
        hooks.append(ProgressHook(stats, total_steps, done))
    if eval_every:
        hooks.append(EvaluationHook(stats, evaluator, eval_every, eval_episodes))
    if log_dir is not None:
        hooks.append(LogHook(stats, log_dir, log_interval, tensorboard, append=done > 0))
    if checkpoint is not None and checkpoint_every:
        hooks.append(CheckpointHook(checkpoint, checkpoint_every))
    if callback is not None:
        hooks.append(CallbackHook(callback))
    return Hooks(stats, hooks)
