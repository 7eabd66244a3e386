"""A Gymnasium env that samples from a FiniteMDP's ``T``."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from bellkit._types import Seed
from bellkit.seeding import make_rng
from bellkit.specs import check_count

if TYPE_CHECKING:
    from bellkit.mdp.model import FiniteMDP


class FiniteMDPEnv(gym.Env[np.int64, np.int64]):
    """Gymnasium env over a :class:`~bellkit.mdp.FiniteMDP`: ``Discrete(S)`` states, ``Discrete(A)`` actions.

    ``reset`` draws the first state from ``mdp.initial``; ``step(a)`` draws a next state from
    ``T[s, a, :]`` and pays ``R[s, a]`` (or the model's transition reward ``r(s, a, s')`` when it
    has them). ``terminated`` is true on entering a terminal state;
    ``truncated`` is true after ``max_steps`` steps. ``info`` holds ``{"prob": P(s'|s, a),
    "action_mask": mask}``, where ``mask`` (int8, Gymnasium's convention as in Taxi) marks the
    actions allowed in the new state.

    A disallowed action (``mdp.allowed``) is a no-op: the state stays, the reward is 0, the step
    counts towards ``max_steps``, and ``info["invalid_action"]`` is True. With ``strict=True`` it
    raises ``ValueError`` instead.

    Args:
        mdp: The model.
        seed: Seed for the env's generator (``reset(seed=...)`` reseeds, as usual).
        max_steps: Truncate episodes after this many steps (``None``: never).
        strict: Raise on a disallowed action instead of ignoring it.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self, mdp: FiniteMDP, seed: Seed = None, max_steps: int | None = None, strict: bool = False
    ) -> None:
        self.mdp = mdp
        self.max_steps = check_count("max_steps", max_steps, none=True)
        self.observation_space = gym.spaces.Discrete(mdp.n_states)
        self.action_space = gym.spaces.Discrete(mdp.n_actions)
        self.strict = bool(strict)
        self._initial_cdf = np.cumsum(mdp.initial)
        masks = np.ones((mdp.n_states, mdp.n_actions), dtype=np.int8)
        if mdp.allowed is not None:
            masks = mdp.allowed.astype(np.int8)
        masks.flags.writeable = False
        self._masks = masks
        self._state: int | None = None
        self._steps = 0
        if seed is not None:
            self._np_random = make_rng(seed)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.int64, dict[str, Any]]:
        """Start an episode in a state drawn from ``mdp.initial``."""
        super().reset(seed=seed)
        u = self.np_random.random()
        s = int(np.searchsorted(self._initial_cdf, u, side="right"))
        self._state = min(s, self.mdp.n_states - 1)
        self._steps = 0
        return np.int64(self._state), {
            "prob": float(self.mdp.initial[self._state]),
            "action_mask": self._masks[self._state].copy(),
        }

    def step(self, action: Any) -> tuple[np.int64, float, bool, bool, dict[str, Any]]:
        """Take ``action``; returns ``(s_next, reward, terminated, truncated, info)``."""
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        s, a = self._state, int(action)
        if not self._masks[s, a]:
            if self.strict:
                raise ValueError(f"action {a} is not allowed in state {s}")
            self._steps += 1
            truncated = self.max_steps is not None and self._steps >= self.max_steps
            info = {"prob": 1.0, "action_mask": self._masks[s].copy(), "invalid_action": True}
            return np.int64(s), 0.0, False, truncated, info
        nxt, p = self.mdp.transition_row(s, a)
        spread = 0.0 if self.mdp.uniform is None else float(self.mdp.uniform[s * self.mdp.n_actions + a])
        x = self.np_random.random()
        if x < spread or nxt.size == 0:  # the uniform part of the row (see FiniteMDP.uniform)
            s_next = min(int(self.np_random.random() * self.mdp.n_states), self.mdp.n_states - 1)
        else:
            k = int(np.searchsorted(np.cumsum(p), x - spread, side="right"))
            s_next = int(nxt[min(k, nxt.size - 1)])
        prob = spread / self.mdp.n_states + float(p[nxt == s_next].sum())
        reward = self.mdp.step_reward(s, a, s_next)
        self._state = s_next
        self._steps += 1
        terminated = bool(self.mdp.terminal[s_next])
        truncated = self.max_steps is not None and self._steps >= self.max_steps and not terminated
        return (
            np.int64(s_next),
            reward,
            terminated,
            truncated,
            {"prob": prob, "action_mask": self._masks[s_next].copy()},
        )
