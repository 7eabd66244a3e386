"""The whole DQN run as one compiled function, and many seeds of it in one call.

For an environment written in JAX (:mod:`bellkit.deep.envs`), acting, stepping the env, storing,
updating the target and training are all inside ``lax.scan``; ``jax.vmap`` over the seeds trains
them side by side. The loop is the same as the Gymnasium agent's (the same ``DQNCore`` functions,
the same counters), only the environment differs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from bellkit._interrupt import interruptible
from bellkit._types import Seed
from bellkit.deep import replay as rb
from bellkit.deep.config import DQNConfig
from bellkit.deep.envs import JaxEnv, make_jax_env
from bellkit.deep.updates import DQNCore, Params, TrainState
from bellkit.seeding import seed_list
from bellkit.specs import check_number


@dataclass(frozen=True)
class ManyResult:
    """What ``train_many`` returns; arrays have a leading seed axis.

    Attributes:
        config: The configuration trained.
        seeds: The seeds, in order.
        total_steps: Environment steps per seed.
        params: Final online weights, one set per seed (a pytree of arrays with a leading seed axis).
        episode_end: Environment step (1-based, summed over vector envs) at which each episode ended,
            per seed; ragged, so a tuple of 1-D arrays.
        episode_return: Return of each of those episodes.
        eval_returns: Returns of the final greedy policy, ``(seeds, eval_episodes)``.
        losses: Mean loss of each training phase, ``(seeds, phases)`` (NaN before learning starts).
    """

    config: DQNConfig
    seeds: tuple[int, ...]
    total_steps: int
    params: Params
    episode_end: tuple[np.ndarray, ...]
    episode_return: tuple[np.ndarray, ...]
    eval_returns: np.ndarray
    losses: np.ndarray

    def __repr__(self) -> str:
        from bellkit._display import short_repr

        return short_repr(self, ("seeds", "total_steps", "eval_returns"))

    def _repr_html_(self) -> str:
        """The notebook view: seeds and steps, the episodes finished, and the final greedy returns."""
        from bellkit._display import card, mean_pm, num

        last = [r[-10:].mean() if r.size else np.nan for r in self.episode_return]
        facts = [
            ("seeds x steps", f"{num(len(self.seeds))} x {num(self.total_steps)}"),
            ("episodes per seed", mean_pm([r.size for r in self.episode_return])),
            ("mean return, last 10 training episodes", mean_pm(last)),
            ("final greedy return", mean_pm(self.eval_returns.mean(axis=1))),
        ]
        return card("ManyResult", facts)

    def learning_curve(self, points: int = 50, window: int = 10) -> tuple[np.ndarray, np.ndarray]:
        """Mean return of the last ``window`` finished episodes at ``points`` evenly spaced steps.

        Returns:
            ``(steps, returns)`` with ``returns`` of shape ``(seeds, points)`` (NaN before an episode ends).
        """
        steps = np.linspace(self.total_steps / points, self.total_steps, points)
        curves = np.full((len(self.seeds), points), np.nan)
        for i, (ends, rets) in enumerate(zip(self.episode_end, self.episode_return, strict=True)):
            for j, s in enumerate(steps):
                done = rets[ends <= s]
                if done.size:
                    curves[i, j] = done[-window:].mean()
        return steps, curves


def _run_fn(core: DQNCore, env: JaxEnv, total_steps: int, eval_episodes: int) -> Any:
    cfg = core.config
    n_envs = cfg.num_envs
    phases, rest = divmod(total_steps // n_envs, cfg.train_freq)
    horizon = core.exploration_horizon(total_steps)

    Carry = tuple[TrainState, Any, jax.Array, jax.Array]  # state, env states, observations, new episode

    def env_step(carry: Carry, _: None) -> tuple[Any, Any]:
        state, env_state, obs, new_episode = carry
        state, action = core.act(state, obs, horizon, new_episode)
        env_state, ts = jax.vmap(env.step)(env_state, action)
        done = ts.terminated | ts.truncated
        state = core.store(state, rb.Step(obs, action, ts.reward, ts.final_obs, ts.terminated, done))
        state = core.maybe_update_target(
            state, core.decisions(state.vec_steps, state.env_steps).update_target
        )
        return (state, env_state, ts.obs, done), (done, ts.episode_return)

    def phase(carry: Carry, _: None) -> tuple[Any, Any]:
        carry, (done, ret) = jax.lax.scan(env_step, carry, None, length=cfg.train_freq)
        state, env_state, obs, new_episode = carry
        # A phase ends on a multiple of train_freq: the rule's other conditions decide.
        due = core.decisions(state.vec_steps, state.env_steps).train
        state, loss = core.maybe_train(state, due, total_steps)
        return (state, env_state, obs, new_episode), (done, ret, loss)

    def run(key: jax.Array) -> Any:
        k_train, k_env, k_eval = jax.random.split(key, 3)
        state = core.init(k_train)
        env_state, obs = jax.vmap(env.reset)(jax.random.split(k_env, n_envs))
        # the run's constants (DeepSea's action mapping) are its first env's, shared by all
        shared = jax.tree.map(lambda x: jnp.broadcast_to(x[0], x.shape), env_state.params)
        env_state = env_state._replace(params=shared)
        start = (state, env_state, obs, jnp.ones((n_envs,), jnp.bool_))
        carry, (done, ret, loss) = jax.lax.scan(phase, start, None, length=phases)
        if rest:
            carry, (done_r, ret_r) = jax.lax.scan(env_step, carry, None, length=rest)
        else:
            done_r = jnp.zeros((0, n_envs), jnp.bool_)
            ret_r = jnp.zeros((0, n_envs), jnp.float32)
        done = jnp.concatenate([done.reshape(-1, n_envs), done_r])
        ret = jnp.concatenate([ret.reshape(-1, n_envs), ret_r])
        params, prior = carry[0].params, carry[0].prior_params
        constants = jax.tree.map(lambda x: x[0], carry[1].params)
        evals = evaluate_jax(core, params, env, k_eval, eval_episodes, prior, constants)
        return params, done, ret, loss, evals

    return run


def evaluate_jax(
    core: DQNCore,
    params: Params,
    env: JaxEnv,
    key: jax.Array,
    episodes: int,
    prior: Params | None = None,
    constants: jax.Array | None = None,
) -> jax.Array:
    """Returns of ``episodes`` greedy episodes on a JAX env (each run to its end or step limit).

    ``prior``: an ensemble's prior networks (its greedy policy is the mean or the vote of its heads).
    ``constants``: the env's per-run constants to evaluate on (DeepSea's mapping: the one trained on).
    """

    def one(k: jax.Array) -> jax.Array:
        env_state, obs = env.reset(k)
        if constants is not None:
            env_state = env_state._replace(params=constants)

        def body(c: tuple[Any, jax.Array, jax.Array, jax.Array], _: None) -> tuple[Any, None]:
            es, o, total, alive = c
            a = core.greedy(params, o[None], prior)[0]
            es, ts = env.step(es, a)
            total = total + jnp.where(alive, ts.reward, 0.0)
            alive = alive & ~(ts.terminated | ts.truncated)
            return (es, ts.obs, total, alive), None

        init = (env_state, obs, jnp.float32(0.0), jnp.bool_(True))
        final, _ = jax.lax.scan(body, init, None, length=env.max_episode_steps)
        total: jax.Array = final[2]
        return total

    returns: jax.Array = jax.vmap(one)(jax.random.split(key, episodes))
    return returns


def train_many(
    config: DQNConfig,
    env: JaxEnv | str,
    seeds: int | Sequence[Seed],
    total_steps: int,
    *,
    seed: Seed = 0,
    eval_episodes: int = 20,
) -> ManyResult:
    """Train one DQN per seed, all in one compiled, vectorised call.

    Args:
        config: Hyperparameters (the same meaning as for :class:`bellkit.deep.DQN`).
        env: A JAX env (:mod:`bellkit.deep.envs`: CartPole, Acrobot, MountainCar, DeepSea) or its
            Gymnasium id (``bellkit/DeepSea-v0`` is DeepSea of size 10; pass ``DeepSea(size)`` for others).
        seeds: An int ``n`` is ``n`` runs whose seeds are spawned from ``seed``; a list, tuple or
            range names the seeds (each an int, used as ``DQN(..., seed=s)`` would use it, or
            any other :data:`~bellkit._types.Seed` form, reduced to one): the meaning
            :func:`bellkit.seeding.seed_list` gives ``seeds`` everywhere.
        total_steps: Environment steps per seed (summed over ``config.num_envs``). A last partial
            training phase is collected but not trained on.
        seed: The entry seed an int ``seeds`` spawns from.
        eval_episodes: Greedy evaluation episodes per seed after training.

    Returns:
        A :class:`ManyResult`. Seed ``s`` gives the same numbers whatever other seeds it trains with
        on short runs; over long ones XLA's batched matmuls may round differently (docs/dqn.md).
    """
    jax_env = make_jax_env(env) if isinstance(env, str) else env
    run_seeds = seed_list(seeds, seed, bits=32)
    total_steps = check_number(
        "total_steps",
        total_steps,
        low=config.num_envs,
        integer=True,
        allowed=f"an integer >= num_envs ({config.num_envs})",
    )
    eval_episodes = check_number("eval_episodes", eval_episodes, low=1, integer=True)
    core = DQNCore(config, jax_env.obs_shape, jax_env.obs_dtype, jax_env.num_actions)
    core.require_memory(len(run_seeds))  # before anything is traced or allocated

    def compiled() -> Any:
        run = _run_fn(core, jax_env, total_steps, eval_episodes)
        keys = jnp.stack([jax.random.key_data(jax.random.key(s)) for s in run_seeds])
        trainer = jax.jit(jax.vmap(lambda k: run(jax.random.wrap_key_data(k))))
        return jax.device_get(trainer(keys))

    # Every JAX call (the eager ones that build the network's layout too) is traced, compiled, run and
    # fetched in a helper thread: Ctrl-C is seen at once, even while XLA compiles.
    params, done, ret, loss, evals = interruptible("train_many", compiled)
    done_np, ret_np = np.asarray(done), np.asarray(ret)
    n_envs = config.num_envs
    ends, returns = [], []
    for i in range(len(run_seeds)):
        t_idx, e_idx = np.nonzero(done_np[i])
        order = np.lexsort((e_idx, t_idx))
        ends.append((t_idx[order] + 1) * n_envs)
        returns.append(ret_np[i][t_idx[order], e_idx[order]].astype(np.float64))
    return ManyResult(
        config=config,
        seeds=tuple(run_seeds),
        total_steps=total_steps,
        params=params,
        episode_end=tuple(ends),
        episode_return=tuple(returns),
        eval_returns=np.asarray(evals, dtype=np.float64),
        losses=np.asarray(loss, dtype=np.float64),
    )
