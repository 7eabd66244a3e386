"""The classic small POMDPs, built from their definitions.

Each builder cites its source; none is read from a file (the collections' files are under other
licences, and the tests read them only where they are fetched).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bellkit.pomdp.model import FinitePOMDP
from bellkit.pomdp.testbeds import ROCK_SAMPLES, four_by_three, rock_sample, tag
from bellkit.specs import Form, Param, Registry

__all__ = ["MODELS", "NAMED", "baby", "resolve", "tiger"]


def tiger(gamma: float = 0.95, listen_accuracy: float = 0.85) -> FinitePOMDP:
    """The tiger problem (Kaelbling, Littman and Cassandra 1998, Section 5.1; pomdp-solve's ``tiger.95``).

    A tiger is behind the left or the right door. Listening costs 1 and hears the tiger's side with
    probability ``listen_accuracy``; opening the tiger's door costs 100, the other door pays 10, and
    either opening resets the problem (the tiger is placed at random again, the observation is
    uninformative).

    Args:
        gamma: Discount factor (0.95 in pomdp-solve's file; R's ``pomdp`` package uses 0.75).
        listen_accuracy: Probability that listening hears the correct side.
    """
    p = float(listen_accuracy)
    T = np.zeros((2, 3, 2))
    T[:, 0, :] = np.eye(2)  # listening leaves the tiger where it is
    T[:, 1:, :] = 0.5  # opening a door resets it
    Z = np.full((3, 2, 2), 0.5)
    Z[0] = [[p, 1 - p], [1 - p, p]]
    R = np.array([[-1.0, -100.0, 10.0], [-1.0, 10.0, -100.0]])
    return FinitePOMDP(
        T, Z, R, gamma, [0.5, 0.5],
        states=("tiger-left", "tiger-right"),
        actions=("listen", "open-left", "open-right"),
        observations=("tiger-left", "tiger-right"),
    )  # fmt: skip


def baby(
    gamma: float = 0.9,
    r_hungry: float = -10.0,
    r_feed: float = -5.0,
    p_become_hungry: float = 0.1,
    p_cry_when_hungry: float = 0.8,
    p_cry_when_not_hungry: float = 0.1,
) -> FinitePOMDP:
    """The crying baby (Kochenderfer 2015, *Decision Making Under Uncertainty*; POMDPModels.jl BabyPOMDP).

    The baby is hungry or full; feeding makes it full, ignoring a full baby leaves it hungry with
    probability ``p_become_hungry`` and a hungry one stays hungry. It cries with probability
    ``p_cry_when_hungry`` or ``p_cry_when_not_hungry`` (seen in the state after the action).
    A hungry baby costs ``r_hungry`` a step, feeding ``r_feed``. It starts full.
    """
    q = float(p_become_hungry)
    T = np.zeros((2, 2, 2))  # states (full, hungry); actions (feed, ignore)
    T[:, 0, 0] = 1.0
    T[0, 1] = [1 - q, q]
    T[1, 1] = [0.0, 1.0]
    Z = np.zeros((2, 2, 2))  # observations (quiet, crying)
    Z[:, 0] = [1 - p_cry_when_not_hungry, p_cry_when_not_hungry]
    Z[:, 1] = [1 - p_cry_when_hungry, p_cry_when_hungry]
    R = np.array([[r_feed, 0.0], [r_hungry + r_feed, r_hungry]])
    return FinitePOMDP(
        T, Z, R, gamma, [1.0, 0.0],
        states=("full", "hungry"), actions=("feed", "ignore"), observations=("quiet", "crying"),
    )  # fmt: skip


MODELS: dict[str, Callable[[], FinitePOMDP]] = {
    "tiger": tiger,
    "baby": baby,
    "4x3": four_by_three,
    "tag": tag,
}
"""The models with no parameter, by name."""

NAMED = Registry(
    "POMDP",
    (
        *(Form(name, (), build) for name, build in MODELS.items()),
        Form(
            "rock-sample",
            (Param("NAME", "str", default="zmdp-4-4", choices=tuple(ROCK_SAMPLES)),),
            rock_sample,
            note="ZMDP's instances",
        ),
    ),
)
"""Every named model, by the spec ``resolve`` and ``bellkit pomdp`` take (``rock-sample:zmdp-7-8``)."""


def resolve(spec: str, gamma: float | None = None) -> FinitePOMDP:
    """A model by its spec in :data:`NAMED` (``tiger``, ``rock-sample:zmdp-5-5``), or read from a file.

    Args:
        spec: The spec, or a ``.pomdp`` or ``.npz`` file.
        gamma: A discount replacing the model's own (``None``: keep it).

    Raises:
        ValueError: For an unknown name (listing the known ones) or a file that cannot be read.
    """
    from pathlib import Path

    if spec.split(":")[0] in (*MODELS, "rock-sample"):
        model: FinitePOMDP = NAMED.parse(spec)
    elif spec.lower().endswith(".pomdp"):
        from bellkit.pomdp.fileformat import read_pomdp

        model = read_pomdp(spec)
    elif spec.lower().endswith(".npz"):
        model = FinitePOMDP.load(spec)
    else:
        hint = " (no such file)" if not Path(spec).exists() else ""
        raise ValueError(
            f"unknown POMDP {spec!r}{hint}; use {NAMED.allowed()}, a .pomdp file or a saved .npz"
        )
    return model if gamma is None else model.replace(gamma=gamma)
