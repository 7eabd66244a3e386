"""Several Gymnasium envs stepped in a plain Python loop, for the DQN agent.

``HostEnvs`` does what ``gymnasium.vector.SyncVectorEnv`` does with ``AutoresetMode.SAME_STEP``
(step every env, reset those whose episode ended in the same call, keep the final observations),
with the same seeds and the same calls on each env, so the numbers are the same. It skips the
vector env's generic machinery (space batching, info merging, deep copies), which costs about
twice CartPole's own step; the agent uses it for the envs it makes itself.
"""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np


class HostEnvs:
    """``num_envs`` envs stepped one after the other; an env whose episode ends is reset at once.

    Args:
        envs: The environments (each a ``gymnasium.Env``), all with the same spaces.

    Attributes:
        envs: The environments.
        num_envs: How many.
        single_observation_space: One env's observation space.
        single_action_space: One env's action space.
        spec: The first env's spec (None if it has none).
    """

    def __init__(self, envs: list[gym.Env[Any, Any]]) -> None:
        self.envs = envs
        self.num_envs = len(envs)
        self.single_observation_space = envs[0].observation_space
        self.single_action_space = envs[0].action_space
        self.spec = envs[0].spec

    def reset(self, *, seed: int | None = None) -> tuple[np.ndarray, list[dict[str, Any]]]:
        """Reset every env; env ``i`` gets ``seed + i`` (as a Gymnasium vector env seeds them)."""
        obs, infos = [], []
        for i, env in enumerate(self.envs):
            o, info = env.reset(seed=None if seed is None else seed + i)
            obs.append(o)
            infos.append(info)
        return np.stack(obs), infos

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every env with its action; returns the vector env's five values.

        The info holds ``final_obs`` (the observation each ended episode reached, None for the others)
        and ``infos`` (each env's own info: its reset's where the episode ended, with the step's
        under ``final_info``).
        """
        obs, rewards, terminated, truncated, final_obs, infos = [], [], [], [], [], []
        for env, action in zip(self.envs, actions, strict=True):
            o, r, term, trunc, info = env.step(action)
            final = None
            if term or trunc:
                final = o
                o, reset_info = env.reset()
                info = {**reset_info, "final_info": info}
            obs.append(o)
            rewards.append(r)
            terminated.append(term)
            truncated.append(trunc)
            final_obs.append(final)
            infos.append(info)
        return (
            np.array(obs[0])[None] if len(obs) == 1 else np.stack(obs),  # copies: envs may reuse buffers
            np.array(rewards, np.float64),
            np.array(terminated, np.bool_),
            np.array(truncated, np.bool_),
            {"final_obs": final_obs, "infos": infos},
        )

    def close(self) -> None:
        """Close every env."""
        for env in self.envs:
            env.close()


#: The numpy bit generators a checkpoint may name (the name is looked up, so it is checked first).
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")


def bit_generator(state: Any) -> np.random.BitGenerator:
    """A fresh numpy bit generator of the kind ``state`` names, with that state; only allow-listed kinds."""
    name = state.get("bit_generator") if isinstance(state, dict) else None
    if name not in BIT_GENERATORS:
        raise ValueError(f"checkpoint names bit generator {name!r}; allowed: {', '.join(BIT_GENERATORS)}")
    bitgen: np.random.BitGenerator = getattr(np.random, name)()
    bitgen.state = state
    return bitgen


class Replayable(gym.Wrapper[Any, Any, Any, Any]):
    """Records what rebuilds this env's state without pickling it: how it was last reset, then the actions."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        self.record: dict[str, Any] = {"seed": None, "rng": None, "actions": []}
        masks = getattr(env.unwrapped, "action_masks", None)
        self._action_masks = masks if callable(masks) else None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        """Reset, recording the seed (or the RNG state it starts from) and forgetting the actions."""
        rng = None if seed is not None else self.env.unwrapped.np_random.bit_generator.state
        obs, info = self.env.reset(seed=seed, options=options)
        self.record = {"seed": seed, "rng": rng, "options": options, "actions": []}
        return obs, self._with_mask(info)

    def step(self, action: Any) -> Any:
        """Step, recording the action."""
        self.record["actions"].append(int(action))
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._with_mask(info)

    def _with_mask(self, info: dict[str, Any]) -> dict[str, Any]:
        """The info with ``action_mask`` from ``env.action_masks()`` where the env has that method."""
        if self._action_masks is None or "action_mask" in info:
            return info
        return {**info, "action_mask": np.asarray(self._action_masks(), np.bool_)}

    def restore(self, record: dict[str, Any]) -> Any:
        """Put the env back in the state the record describes; returns the current observation."""
        if record["seed"] is not None:
            obs, _ = self.env.reset(seed=record["seed"], options=record.get("options"))
        else:
            state = record["rng"]
            bitgen = bit_generator(state)
            bitgen.state = state
            self.env.unwrapped.np_random = np.random.Generator(bitgen)
            obs, _ = self.env.reset(options=record.get("options"))
        for a in record["actions"]:
            obs, *_ = self.env.step(a)
        self.record = json.loads(json.dumps(record))
        return obs
