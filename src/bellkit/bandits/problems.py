"""k-armed bandit problems: Bernoulli, Gaussian, Sutton & Barto's 10-armed testbed (also non-stationary).

Each problem gives the simulator per-run arm means and draws rewards for whole batches of runs at
once; ``to_env()`` gives the same problem as a Gymnasium env with one-step episodes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from bellkit._types import FloatArray, Seed
from bellkit.specs import check_count, check_number

if TYPE_CHECKING:
    from bellkit.bandits.env import BanditEnv

__all__ = ["PROBLEMS", "BernoulliBandit", "GaussianBandit", "Testbed", "make_problem"]


def _means(values: Any, name: str) -> FloatArray:
    arr = np.array(values, dtype=np.float64).ravel()
    if arr.size < 2:
        raise ValueError(f"{name} needs at least 2 arms, got {arr.size}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{name}: mean of arm {int(bad[0])} is {arr[bad[0]]}, not finite")
    arr.flags.writeable = False
    return arr


class _FixedArms:
    """What problems with the same arm means in every run share."""

    means: FloatArray

    @property
    def k(self) -> int:
        """Number of arms."""
        return int(self.means.size)

    def run_means(self, runs: int, rng: np.random.Generator) -> FloatArray:
        """Arm means for each run ``(runs, k)`` (the same for every run)."""
        return np.broadcast_to(self.means, (runs, self.k)).copy()

    def drift(self, means: FloatArray, rng: np.random.Generator) -> None:
        """Stationary: nothing changes."""

    def to_env(self, seed: Seed = None) -> BanditEnv:
        """This problem as a Gymnasium env."""
        from bellkit.bandits.env import BanditEnv

        return BanditEnv(self, seed)


@dataclass(frozen=True, eq=False)
class BernoulliBandit(_FixedArms):
    """Arm ``i`` pays 1 with probability ``means[i]``, else 0 (the lecture's ``R : A -> Delta({0, 1})``)."""

    means: FloatArray
    """Success probability of each arm, in [0, 1]."""

    def __post_init__(self) -> None:
        arr = _means(self.means, "BernoulliBandit")
        bad = np.flatnonzero((arr < 0) | (arr > 1))
        if bad.size:
            raise ValueError(f"BernoulliBandit: arm {int(bad[0])} has mean {arr[bad[0]]}, outside [0, 1]")
        object.__setattr__(self, "means", arr)

    def rewards(self, means: FloatArray, actions: Any, noise: FloatArray) -> FloatArray:
        """Rewards of the chosen arms, from common uniforms ``noise`` (one per run)."""
        return np.asarray(noise < means[np.arange(means.shape[0]), actions], dtype=np.float64)

    def noise(self, runs: int, rng: np.random.Generator) -> FloatArray:
        """One step's common random numbers."""
        return rng.random(runs)


@dataclass(frozen=True, eq=False)
class GaussianBandit(_FixedArms):
    """Arm ``i`` pays ``Normal(means[i], sd^2)``."""

    means: FloatArray
    """Mean reward of each arm."""
    sd: float = 1.0
    """Reward standard deviation (the same for every arm)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "means", _means(self.means, "GaussianBandit"))
        if not (np.isfinite(self.sd) and self.sd > 0):
            raise ValueError(f"GaussianBandit: sd must be positive, got {self.sd}")

    def rewards(self, means: FloatArray, actions: Any, noise: FloatArray) -> FloatArray:
        """Rewards of the chosen arms, from common standard normals ``noise``."""
        return np.asarray(means[np.arange(means.shape[0]), actions] + self.sd * noise)

    def noise(self, runs: int, rng: np.random.Generator) -> FloatArray:
        """One step's common random numbers."""
        return rng.standard_normal(runs)


@dataclass(frozen=True, eq=False)
class Testbed:
    """Sutton & Barto's k-armed testbed: a fresh problem per run, ``q*(a) ~ N(offset, 1)``.

    Rewards are ``N(q*(a), 1)``. With ``walk_sd > 0`` the means take independent random-walk steps
    ``N(0, walk_sd^2)`` after every step (Exercise 2.5, non-stationary; start all equal there with
    ``mean_sd=0``).

    References:
        Sutton and Barto, Reinforcement Learning: An Introduction, 2nd ed., 2018, Section 2.3;
        Exercise 2.5.
    """

    k: int = 10
    """Number of arms."""
    offset: float = 0.0
    """Mean of the arm means (Figure 2.5 uses +4)."""
    mean_sd: float = 1.0
    """Spread of the arm means."""
    reward_sd: float = 1.0
    """Reward noise."""
    walk_sd: float = 0.0
    """Random-walk step of the means per step (0: stationary)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", check_count("Testbed k (arms)", self.k, low=2))
        for name in ("mean_sd", "reward_sd", "walk_sd"):
            object.__setattr__(
                self, name, check_number(f"Testbed: {name}", getattr(self, name), low=0.0, finite=True)
            )

    def run_means(self, runs: int, rng: np.random.Generator) -> FloatArray:
        """A fresh set of arm means for each run ``(runs, k)``."""
        return self.offset + self.mean_sd * rng.standard_normal((runs, self.k))

    def rewards(self, means: FloatArray, actions: Any, noise: FloatArray) -> FloatArray:
        """Rewards of the chosen arms, from common standard normals ``noise``."""
        return np.asarray(means[np.arange(means.shape[0]), actions] + self.reward_sd * noise)

    def noise(self, runs: int, rng: np.random.Generator) -> FloatArray:
        """One step's common random numbers."""
        return rng.standard_normal(runs)

    def drift(self, means: FloatArray, rng: np.random.Generator) -> None:
        """The random walk of the means (in place), when ``walk_sd > 0``."""
        if self.walk_sd > 0:
            means += self.walk_sd * rng.standard_normal(means.shape)

    def to_env(self, seed: Seed = None) -> BanditEnv:
        """One testbed problem (drawn from ``seed``) as a Gymnasium env."""
        from bellkit.bandits.env import BanditEnv

        return BanditEnv(self, seed)


#: The k-armed problems by name (``bellkit bandit PROBLEM``, the explorer's bandit section).
PROBLEMS: tuple[str, ...] = ("testbed", "nonstationary", "bernoulli", "gaussian")


def make_problem(
    name: str, means: Any = None, k: int = 10, offset: float = 0.0, sd: float = 1.0
) -> BernoulliBandit | GaussianBandit | Testbed:
    """A k-armed problem by name: the one constructor the command line and the explorer share.

    Args:
        name: ``testbed`` (Sutton & Barto's testbed), ``nonstationary`` (its random-walk variant,
            Exercise 2.5), ``bernoulli`` or ``gaussian`` (fixed arm ``means``).
        means: The arm means, for ``bernoulli`` and ``gaussian`` only.
        k: Arms of the testbed.
        offset: Mean of the testbed's arm means (Figure 2.5 uses +4).
        sd: Reward standard deviation of ``gaussian``.

    Raises:
        ValueError: For an unknown name, means missing or given where they do not belong, or
            means out of range.
    """
    if name not in PROBLEMS:
        raise ValueError(f"unknown bandit problem {name!r}; known: {', '.join(PROBLEMS)}")
    if name in ("bernoulli", "gaussian"):
        if means is None or (not isinstance(means, str) and len(means) == 0):
            raise ValueError(f"{name} needs arm means, e.g. [0.5, 0.6]")
        return BernoulliBandit(means) if name == "bernoulli" else GaussianBandit(means, sd)
    if means is not None:
        raise ValueError(f"{name} takes no arm means (got {means!r})")
    if name == "nonstationary":
        return Testbed(k=k, mean_sd=0.0, walk_sd=0.01, offset=offset)
    return Testbed(k=k, offset=offset)
