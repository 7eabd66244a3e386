"""The DQN configuration: one frozen dataclass, validated when it is made."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from bellkit.specs import check_count, check_number

Loss = Literal["huber", "squared"]
Activation = Literal["relu", "tanh"]
Distributional = Literal["none", "c51", "qr"]
EnsembleEval = Literal["mean", "vote"]


#: Each count's least value and each other number's rule, declared once and checked in one loop
#: by ``specs.check_count`` / ``check_number`` (a number, never a bool, a string or NaN; then its
#: range), as scikit-learn's ``_parameter_constraints`` declares them. Only the rules that join
#: fields stay code.
_COUNTS: dict[str, int] = {
    **dict.fromkeys(
        (
            "batch_size", "buffer_size", "target_update_interval", "train_freq", "n_step", "num_envs",
            "n_atoms", "ensemble",
        ),
        1,
    ),
    "learning_starts": 0,
}  # fmt: skip
_NUMBERS: dict[str, dict[str, Any]] = {
    "gradient_steps": {"integer": True, "low": -1, "allowed": "an integer >= 1, or -1"},
    "learning_rate": {"low": 0.0, "low_open": True},
    "gamma": {"low": 0.0, "high": 1.0},
    "tau": {"low": 0.0, "high": 1.0, "low_open": True},
    "exploration_fraction": {"low": 0.0, "high": 1.0},
    "exploration_initial_eps": {"low": 0.0, "high": 1.0},
    "exploration_final_eps": {"low": 0.0, "high": 1.0},
    "max_grad_norm": {"low": 0.0, "low_open": True},
    "adam_eps": {"low": 0.0, "low_open": True},
    "v_min": {},
    "v_max": {},
    "priority_alpha": {"low": 0.0},
    "priority_beta": {"low": 0.0, "high": 1.0},
    "priority_eps": {"low": 0.0, "low_open": True},
    "prior_scale": {"low": 0.0},
    "bootstrap_p": {"low": 0.0, "high": 1.0, "low_open": True},
}  # fmt: skip
#: The fields that take one of a few words.
_CHOICES: dict[str, tuple[str, ...]] = {
    "activation": ("relu", "tanh"),
    "loss": ("huber", "squared"),
    "distributional": ("none", "c51", "qr"),
    "ensemble_eval": ("mean", "vote"),
}
#: The fields that are true or false.
_FLAGS = ("double_dqn", "dueling", "prioritized")


@dataclass(frozen=True)
class DQNConfig:
    """Hyperparameters of DQN (Mnih et al. 2015) and the variants bellkit supports.

    The defaults are RL-Zoo's tuned values for CartPole-v1, which solve it (mean return 500) in
    50,000 steps. Step counts follow Stable-Baselines3's meaning, so RL-Zoo's tables can be used as
    they are: ``learning_starts`` and ``target_update_interval`` count environment steps (summed over
    the vector envs), ``train_freq`` counts calls of ``env.step`` on the vector env.

    Attributes:
        learning_rate: Adam's step size.
        batch_size: Transitions per gradient step, sampled uniformly from the replay buffer.
        buffer_size: Capacity of the replay buffer (transitions, over all vector envs); the oldest
            transitions are overwritten first.
        learning_starts: Environment steps collected before the first gradient step.
        gamma: Discount factor, in [0, 1].
        target_update_interval: Environment steps between target-network updates.
        tau: Target update coefficient: 1.0 copies the online network (hard update); a value in (0, 1)
            moves the target toward it (Polyak averaging, ``target <- tau online + (1 - tau) target``).
        train_freq: Calls of ``env.step`` between training phases.
        gradient_steps: Gradient steps per training phase; -1 means as many as environment steps
            collected in the phase (``train_freq * num_envs``).
        exploration_fraction: Fraction of the run over which epsilon falls linearly.
        exploration_initial_eps: Epsilon at the start of the run.
        exploration_final_eps: Epsilon after ``exploration_fraction`` of the run, kept to the end.
        hidden_sizes: Widths of the hidden layers of the Q-network's multilayer perceptron.
        activation: Nonlinearity between layers.
        loss: ``"huber"`` (delta 1, as in the DQN paper and SB3) or ``"squared"`` (half squared error)
            Bellman error.
        max_grad_norm: Gradients are clipped to this global norm before the Adam step.
        adam_eps: Adam's epsilon (optax's default 1e-8; CleanRL's C51 uses ``0.01 / batch_size``).
        double_dqn: Use Double DQN's target (van Hasselt et al. 2016): the online network picks the
            next action, the target network values it.
        dueling: Use a dueling head (Wang et al. 2016): ``Q = V + A - mean(A)``.
        n_step: Length of the multi-step return used in the target (1 is the one-step Bellman target).
        num_envs: Number of environments stepped together (a Gymnasium vector env).
        distributional: ``"none"`` (one value per action), ``"c51"`` (a categorical distribution on
            ``n_atoms`` evenly spaced returns from ``v_min`` to ``v_max``, Bellemare et al. 2017) or
            ``"qr"`` (``n_atoms`` quantiles, QR-DQN, Dabney et al. 2018).
        n_atoms: Atoms of C51's support, or QR-DQN's quantiles.
        v_min: C51's lowest return.
        v_max: C51's highest return.
        prioritized: Sample the replay buffer in proportion to ``priority ** priority_alpha``
            (proportional prioritized replay, Schaul et al. 2016) and correct with importance weights.
        priority_alpha: How much the priorities count (0: uniform).
        priority_beta: The importance weights' exponent at the start of the run; it rises linearly
            to 1 at the end.
        priority_eps: Added to each new priority (``|TD error| + eps``) so that no transition is
            never sampled again.
        ensemble: Heads of Bootstrapped DQN (Osband et al. 2016), each its own network, target and
            optimizer; 1 is plain DQN. Acting follows one head per episode, drawn at its start.
        prior_scale: Each head adds a fixed random network scaled by this (randomized prior
            functions, Osband et al. 2018); 0 is none.
        bootstrap_p: Each transition trains each head with this probability (the bootstrap mask).
        ensemble_eval: How the greedy policy of an ensemble chooses: ``"mean"`` of the heads'
            values, or the ``"vote"`` of their greedy actions (lowest action on ties).
    """

    learning_rate: float = 2.3e-3
    batch_size: int = 64
    buffer_size: int = 100_000
    learning_starts: int = 1_000
    gamma: float = 0.99
    target_update_interval: int = 10
    tau: float = 1.0
    train_freq: int = 256
    gradient_steps: int = 128
    exploration_fraction: float = 0.16
    exploration_initial_eps: float = 1.0
    exploration_final_eps: float = 0.04
    hidden_sizes: tuple[int, ...] = field(default=(256, 256))
    activation: Activation = "relu"
    loss: Loss = "huber"
    max_grad_norm: float = 10.0
    adam_eps: float = 1e-8
    double_dqn: bool = False
    dueling: bool = False
    n_step: int = 1
    num_envs: int = 1
    distributional: Distributional = "none"
    n_atoms: int = 51
    v_min: float = -10.0
    v_max: float = 10.0
    prioritized: bool = False
    priority_alpha: float = 0.6
    priority_beta: float = 0.4
    priority_eps: float = 1e-6
    ensemble: int = 1
    prior_scale: float = 0.0
    bootstrap_p: float = 1.0
    ensemble_eval: EnsembleEval = "mean"

    def __post_init__(self) -> None:
        """Reject values no run could use, naming the field and the value."""
        object.__setattr__(self, "hidden_sizes", tuple(int(h) for h in self.hidden_sizes))
        for name, low in _COUNTS.items():
            object.__setattr__(self, name, check_count(f"DQNConfig.{name}", getattr(self, name), low=low))
        for name, rule in _NUMBERS.items():
            value = check_number(f"DQNConfig.{name}", getattr(self, name), finite=True, **rule)
            object.__setattr__(self, name, value)
        for name, words in _CHOICES.items():
            if getattr(self, name) not in words:
                allowed = ", ".join(repr(w) for w in words[:-1]) + f" or {words[-1]!r}"
                raise ValueError(f"DQNConfig.{name} must be {allowed}, got {getattr(self, name)!r}")
        for name in _FLAGS:
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"DQNConfig.{name} must be true or false, got {getattr(self, name)!r}")
        # the rules that join fields, or that a range cannot say
        if self.gradient_steps == 0:
            raise ValueError("DQNConfig.gradient_steps must be an integer >= 1, or -1, got 0")
        if not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ValueError(f"DQNConfig.hidden_sizes must be positive widths, got {self.hidden_sizes!r}")
        if self.distributional == "c51" and not (self.n_atoms >= 2 and self.v_min < self.v_max):
            raise ValueError(
                f"C51 needs n_atoms >= 2 and v_min < v_max, got n_atoms={self.n_atoms}, "
                f"v_min={self.v_min!r}, v_max={self.v_max!r}"
            )
        if self.distributional == "qr" and self.n_atoms < 2:
            raise ValueError(f"QR-DQN needs n_atoms >= 2 quantiles, got n_atoms={self.n_atoms}")
        if self.ensemble > 1 and self.distributional != "none":
            raise ValueError(
                f"DQNConfig.ensemble = {self.ensemble} needs distributional = 'none' (an ensemble of "
                f"distributional heads is not supported), got {self.distributional!r}"
            )
        if self.buffer_size < self.num_envs:
            raise ValueError(
                f"DQNConfig.buffer_size ({self.buffer_size}) must hold at least one transition per env "
                f"(num_envs = {self.num_envs})"
            )
        if self.buffer_size < self.batch_size:
            raise ValueError(
                f"DQNConfig.buffer_size ({self.buffer_size}) is smaller than batch_size ({self.batch_size})"
            )
        if self.capacity_per_env < self.n_step + 1:
            raise ValueError(
                f"DQNConfig.buffer_size ({self.buffer_size}) leaves {self.capacity_per_env} slots per env, "
                f"too few for n_step = {self.n_step}"
            )

    @property
    def capacity_per_env(self) -> int:
        """Replay slots per vector env (the buffer is laid out time-major, one column per env)."""
        return self.buffer_size // self.num_envs

    @property
    def atoms(self) -> int:
        """Outputs per action: ``n_atoms`` for a distributional head, else 1."""
        return 1 if self.distributional == "none" else self.n_atoms

    @property
    def updates_per_phase(self) -> int:
        """Gradient steps in one training phase (``gradient_steps`` with -1 resolved)."""
        return self.train_freq * self.num_envs if self.gradient_steps == -1 else self.gradient_steps

    def replace(self, **changes: Any) -> DQNConfig:
        """A copy with some fields changed (validated again).

        Raises:
            ValueError: For an unknown field or a value of the wrong type or range.
        """
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ValueError(
                f"unknown DQNConfig field(s): {', '.join(unknown)}; known: {', '.join(sorted(names))}"
            )
        try:
            return dataclasses.replace(self, **changes)
        except TypeError as exc:
            given = ", ".join(f"{k}={v!r}" for k, v in changes.items())
            raise ValueError(f"invalid DQNConfig value in {given} ({exc})") from None

    def to_dict(self) -> dict[str, Any]:
        """The fields as JSON-ready values."""
        data = dataclasses.asdict(self)
        data["hidden_sizes"] = list(self.hidden_sizes)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DQNConfig:
        """Build a config from :meth:`to_dict`'s output; unknown keys are an error, not ignored."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown DQNConfig field(s): {', '.join(unknown)}")
        values = dict(data)
        if "hidden_sizes" in values:
            values["hidden_sizes"] = tuple(values["hidden_sizes"])
        return cls(**values)


#: The named variants (``bellkit dqn train ENV --preset NAME``): each the fields it changes.
PRESETS: dict[str, dict[str, Any]] = {
    "dqn": {},
    "double": {"double_dqn": True},
    "c51": {"distributional": "c51"},
    "qr-dqn": {"distributional": "qr"},
    "per": {"prioritized": True},
    "rainbow-lite": {
        "distributional": "c51",
        "prioritized": True,
        "n_step": 3,
        "dueling": True,
        "double_dqn": True,
    },
    "bootstrapped": {"ensemble": 10, "prior_scale": 3.0, "bootstrap_p": 0.5, "exploration_final_eps": 0.0},
}


def preset(name: str, base: DQNConfig | None = None, **changes: Any) -> DQNConfig:
    """A variant by name (:data:`PRESETS`) on ``base`` (default ``DQNConfig()``), then ``changes``.

    ``bootstrapped`` acts greedily by its episode's head once learning starts (epsilon falls to 0).

    Raises:
        ValueError: For an unknown name (naming the known ones) or a bad field.
    """
    if name not in PRESETS:
        raise ValueError(f"unknown DQN preset {name!r}; known: {', '.join(PRESETS)}")
    config = base if base is not None else DQNConfig()
    return config.replace(**{**PRESETS[name], **changes})


#: RL-Zoo's tuned DQN hyperparameters (rl-baselines3-zoo, hyperparams/dqn.yml) with their budgets.
RL_ZOO: dict[str, tuple[DQNConfig, int]] = {
    "CartPole-v1": (DQNConfig(), 50_000),
    "Acrobot-v1": (
        DQNConfig(
            learning_rate=6.3e-4,
            batch_size=128,
            buffer_size=50_000,
            learning_starts=0,
            gamma=0.99,
            target_update_interval=250,
            train_freq=4,
            gradient_steps=-1,
            exploration_fraction=0.12,
            exploration_final_eps=0.1,
        ),
        100_000,
    ),
    "MountainCar-v0": (
        DQNConfig(
            learning_rate=4e-3,
            batch_size=128,
            buffer_size=10_000,
            learning_starts=1_000,
            gamma=0.98,
            target_update_interval=600,
            train_freq=16,
            gradient_steps=8,
            exploration_fraction=0.2,
            exploration_final_eps=0.07,
        ),
        120_000,
    ),
}
