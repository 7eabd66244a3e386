"""Building a :class:`~bellkit.mdp.model.FiniteMDP` from functions in the lecture's notation."""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp

from bellkit.mdp.model import FiniteMDP
from bellkit.mdp.validation import label_index, lookup

__all__ = ["DENSE_LIMIT", "model_from_function"]

#: Models with at most this many dense entries ``S*A*S`` are stored dense by the builders.
DENSE_LIMIT = 2_000_000


def model_from_function(
    states: Sequence[Hashable],
    actions: Sequence[Hashable],
    transition: Callable[[Any, Any], Mapping[Any, float]],
    reward: Callable[[Any, Any], float],
    gamma: float,
    terminal: Iterable[Hashable] | None = None,
    initial: Mapping[Hashable, float] | Hashable | None = None,
    sparse: bool | None = None,
) -> FiniteMDP:
    """The model of ``transition(s, a) -> {s_next: p}`` and ``reward(s, a)``.

    See :meth:`FiniteMDP.from_function <bellkit.mdp.model.FiniteMDP.from_function>` for the arguments.
    """
    state_list = list(states)
    action_list = list(actions)
    s_index = label_index(state_list, "states")
    label_index(action_list, "actions")
    n_s, n_a = len(state_list), len(action_list)
    rows: list[int] = []
    cols: list[int] = []
    probs: list[float] = []
    R = np.zeros((n_s, n_a))
    for i, s in enumerate(state_list):
        for j, a in enumerate(action_list):
            successors = transition(s, a)
            if not isinstance(successors, Mapping):
                raise TypeError(
                    f"transition({s!r}, {a!r}) must return a mapping {{s_next: p}}, "
                    f"got {type(successors).__name__}"
                )
            for s_next, p in successors.items():
                if s_next not in s_index:
                    raise ValueError(
                        f"transition({s!r}, {a!r}) names unknown next state {s_next!r}; "
                        f"states are {state_list}"
                    )
                rows.append(i * n_a + j)
                cols.append(s_index[s_next])
                probs.append(float(p))
            R[i, j] = float(reward(s, a))
    T = sp.coo_array((probs, (rows, cols)), shape=(n_s * n_a, n_s)).tocsr()
    T.sum_duplicates()
    use_sparse = sparse if sparse is not None else n_s * n_a * n_s > DENSE_LIMIT
    T_model: Any = T if use_sparse else T.toarray().reshape(n_s, n_a, n_s)
    term = None
    if terminal is not None:
        term = [lookup(s_index, t, "terminal") for t in terminal]
    init = None
    if initial is not None:
        init = np.zeros(n_s)
        if isinstance(initial, Mapping):
            for lab, p in initial.items():
                init[lookup(s_index, lab, "initial")] += float(p)
        else:
            init[lookup(s_index, initial, "initial")] = 1.0
    return FiniteMDP(T_model, R, gamma, states=state_list, actions=action_list, terminal=term, initial=init)
