"""Read a Gymnasium toy-text env's ``P`` table into the arrays of a FiniteMDP."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

#: Action names of the toy-text envs, by the unwrapped env's class name.
ACTION_NAMES: dict[str, tuple[str, ...]] = {
    "FrozenLakeEnv": ("left", "down", "right", "up"),
    "CliffWalkingEnv": ("up", "right", "down", "left"),
    "TaxiEnv": ("south", "north", "east", "west", "pickup", "dropoff"),
}

_DENSE_LIMIT = 2_000_000


def model_arrays_from_gymnasium(env_or_id: Any, **make_kwargs: Any) -> dict[str, Any]:
    """The keyword arguments of ``FiniteMDP`` (all but gamma) for an env with ``unwrapped.P``.

    Raises:
        ValueError: If the env has no ``P`` table or its termination flags depend on more
            than the next state.
    """
    import gymnasium as gym

    from bellkit.gym_make import make_env

    env = make_env(env_or_id, **make_kwargs) if isinstance(env_or_id, str) else env_or_id
    base = env.unwrapped
    name = env_or_id if isinstance(env_or_id, str) else type(base).__name__
    P = getattr(base, "P", None)
    if not isinstance(P, dict):
        raise ValueError(
            f"{name} has no transition table env.unwrapped.P; from_gymnasium needs a toy-text style "
            "env (FrozenLake, CliffWalking, Taxi, ...)"
        )
    obs_space, act_space = env.observation_space, env.action_space
    if not isinstance(obs_space, gym.spaces.Discrete) or not isinstance(act_space, gym.spaces.Discrete):
        raise ValueError(f"{name} must have Discrete observation and action spaces")
    S, A = int(obs_space.n), int(act_space.n)
    rows: list[int] = []
    cols: list[int] = []
    probs: list[float] = []
    R = np.zeros((S, A))
    ends_episode = np.zeros(S, dtype=bool)
    continues: list[tuple[int, int, int]] = []
    for s in range(S):
        if s not in P:
            raise ValueError(f"{name}: P has no entry for state {s}")
        for a in range(A):
            outcomes = P[s].get(a) if isinstance(P[s], dict) else None
            if not outcomes:
                raise ValueError(f"{name}: P[{s}][{a}] is missing or empty")
            for p, s_next, r, done in outcomes:
                rows.append(s * A + a)
                cols.append(int(s_next))
                probs.append(float(p))
                R[s, a] += float(p) * float(r)
                if done:
                    ends_episode[int(s_next)] = True
                elif float(p) > 0:
                    continues.append((s, a, int(s_next)))
    T = sp.coo_array((probs, (rows, cols)), shape=(S * A, S)).tocsr()
    T.sum_duplicates()
    initial = getattr(base, "initial_state_distrib", None)
    if initial is not None:
        initial = np.asarray(initial, dtype=np.float64)
    # A state is terminal when entering it ends the episode. That must not depend on where we came
    # from, at least along the paths an episode can take: from the initial states, through
    # non-terminal states. (Taxi has unreachable states where it does depend on it.)
    conflicts = [(s, a, s2) for s, a, s2 in continues if ends_episode[s2] and not ends_episode[s]]
    if conflicts:
        from bellkit.mdp.graph import can_reach

        start = initial > 0 if initial is not None else ~ends_episode
        coo = T.tocoo()
        graph = sp.csr_array((coo.data > 0, (coo.row // A, coo.col)), shape=(S, S))
        reachable = can_reach(sp.csr_array(graph.T), start & ~ends_episode, within=~ends_episode)
        for s, a, s2 in conflicts:
            if reachable[s]:
                raise ValueError(
                    f"{name}: state {s2} is entered with terminated=True from one transition and "
                    f"terminated=False from state {s}, action {a}; termination must depend only on the "
                    "next state to be a FiniteMDP terminal state"
                )
    T_model: Any = T if S * A * S > _DENSE_LIMIT else T.toarray().reshape(S, A, S)
    desc = getattr(base, "desc", None)  # a toy-text map: its states are its cells, row by row
    grid = None
    if desc is not None and getattr(desc, "ndim", 0) == 2 and desc.size == S:
        grid = (int(desc.shape[0]), int(desc.shape[1]))
    return {
        "T": T_model,
        "R": R,
        "actions": ACTION_NAMES.get(type(base).__name__),
        "terminal": ends_episode,
        "initial": initial,
        "grid": grid,
    }
