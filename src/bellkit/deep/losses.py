"""DQN's pure losses, one function per variant (as rlax names them), and the targets they are built on.

:data:`LOSSES` maps ``DQNConfig.distributional`` to its loss: :func:`dqn_loss` (the Bellman error
of the (Double) DQN target), :func:`c51_loss` (cross-entropy against :func:`categorical_projection`)
and :func:`qr_loss` (:func:`quantile_huber_loss`). Each takes the online outputs at ``s``, the
target network's at ``s'``, the next action and the batch, and returns each sample's loss and
the error its priority is made from.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import optax

from bellkit.deep import replay as rb

__all__ = [
    "LOSSES",
    "bellman_error",
    "c51_loss",
    "categorical_loss",
    "categorical_projection",
    "dqn_loss",
    "next_action",
    "qr_loss",
    "quantile_huber_loss",
    "td_target",
]


def next_action(batch: rb.Batch, chooser: jax.Array) -> jax.Array:
    """``a' = argmax_a chooser(s', a)``, over the actions allowed in ``s'`` when the batch has masks."""
    if batch.next_mask is not None:
        chooser = jnp.where(batch.next_mask, chooser, -jnp.inf)
    return jnp.argmax(chooser, axis=-1)


def at_action(values: jax.Array, action: jax.Array) -> jax.Array:
    """Row ``i``'s entry (or atoms) for ``action[i]``: ``(batch, actions[, atoms]) -> (batch[, atoms])``."""
    index = action.reshape(action.shape + (1,) * (values.ndim - 1))
    return jnp.take_along_axis(values, index, axis=1)[:, 0]


def td_target(batch: rb.Batch, q_next_target: jax.Array, q_next_online: jax.Array | None = None) -> jax.Array:
    """The (n-step) Bellman target ``y = R + discount * Q_target(s', a')``.

    ``a' = argmax Q_target(s', .)`` (DQN), or ``argmax Q_online(s', .)`` when ``q_next_online`` is given
    (Double DQN). ``batch.discount`` already holds ``gamma^m`` and the zero for terminal states. With
    action masks (``batch.next_mask``) the argmax runs over the actions allowed in ``s'`` only.
    """
    a_next = next_action(batch, q_next_target if q_next_online is None else q_next_online)
    return batch.reward + batch.discount * at_action(q_next_target, a_next)


def categorical_projection(
    support: jax.Array, probs: jax.Array, reward: jax.Array, discount: jax.Array
) -> jax.Array:
    """C51's target: the distribution of ``reward + discount * Z`` projected onto ``support``.

    Each shifted atom ``Tz_j = clip(r + discount z_j, v_min, v_max)`` lies between support points
    ``l = floor(b_j)`` and ``u = ceil(b_j)``, ``b_j = (Tz_j - v_min) / dz``, and gives them
    ``p_j (u - b_j)`` and ``p_j (b_j - l)`` (Bellemare et al. 2017, Algorithm 1); an atom exactly on
    a point (``l = u``) gives it all of ``p_j``. That is ``m_i = sum_j p_j max(0, 1 - |Tz_j - z_i| / dz)``,
    computed with two scatter-adds of ``batch x atoms`` entries rather than the ``atoms^2`` kernel.

    Args:
        support: The atoms ``z``, evenly spaced, ``(atoms,)``.
        probs: ``p_j``, the next state's distribution for the chosen action, ``(batch, atoms)``.
        reward: ``(batch,)``.
        discount: ``(batch,)``, 0 where the episode terminated.

    Returns:
        ``(batch, atoms)`` probabilities.
    """
    n = support.shape[0]
    dz = support[1] - support[0]
    shifted = jnp.clip(reward[:, None] + discount[:, None] * support[None, :], support[0], support[-1])
    b = jnp.clip((shifted - support[0]) / dz, 0.0, n - 1)
    lower, upper = jnp.floor(b), jnp.ceil(b)
    to_lower = probs * jnp.where(upper == lower, 1.0, upper - b)
    to_upper = probs * (b - lower)
    rows = jnp.broadcast_to(jnp.arange(probs.shape[0])[:, None], probs.shape)
    m = jnp.zeros_like(probs).at[rows, lower.astype(jnp.int32)].add(to_lower)
    projected: jax.Array = m.at[rows, upper.astype(jnp.int32)].add(to_upper)
    return projected


def categorical_loss(logits: jax.Array, target: jax.Array) -> jax.Array:
    """Cross-entropy ``-sum_i m_i log p_i`` of the predicted atoms (logits) against the target ``m``."""
    loss: jax.Array = -jnp.sum(target * jax.nn.log_softmax(logits, axis=-1), axis=-1)
    return loss


def quantile_huber_loss(quantiles: jax.Array, target: jax.Array, kappa: float = 1.0) -> jax.Array:
    """QR-DQN's loss: ``sum_i mean_j |tau_i - 1{u_ij < 0}| L_kappa(u_ij) / kappa``, ``u_ij = T_j - theta_i``.

    ``tau_i = (2i + 1) / (2N)`` are the quantile midpoints and ``L_kappa`` the Huber loss (Dabney et
    al. 2018, eq. 10).

    Args:
        quantiles: ``theta_i(s, a)``, ``(batch, N)``.
        target: ``T_j = r + discount theta_j(s', a')``, ``(batch, N')``.
        kappa: The Huber threshold.
    """
    n = quantiles.shape[-1]
    tau = (jnp.arange(n, dtype=jnp.float32) + 0.5) / n
    u = target[:, None, :] - quantiles[:, :, None]  # (batch, i, j)
    huber = optax.huber_loss(u, delta=kappa)
    weight = jnp.abs(tau[None, :, None] - (u < 0).astype(jnp.float32))
    loss: jax.Array = jnp.sum(jnp.mean(weight * huber / kappa, axis=-1), axis=-1)
    return loss


def bellman_error(kind: str, td: jax.Array) -> jax.Array:
    """Per-sample loss of the TD error ``td = Q(s, a) - y``: optax's Huber (delta 1) or half squared."""
    loss: jax.Array = optax.huber_loss(td, delta=1.0) if kind == "huber" else optax.l2_loss(td)
    return loss


Loss = Callable[[jax.Array, jax.Array, jax.Array, rb.Batch, Any, str], tuple[jax.Array, jax.Array]]


def dqn_loss(
    out: jax.Array, target_next: jax.Array, a_next: jax.Array, batch: rb.Batch, support: Any, kind: str
) -> tuple[jax.Array, jax.Array]:
    """DQN: the Bellman error of ``Q(s, a)`` against ``y = R + discount Q_target(s', a')``.

    The priority is ``|TD error|``.
    """
    y = jax.lax.stop_gradient(batch.reward + batch.discount * at_action(target_next, a_next))
    td = at_action(out, batch.action) - y
    return bellman_error(kind, td), jnp.abs(td)


def c51_loss(
    out: jax.Array, target_next: jax.Array, a_next: jax.Array, batch: rb.Batch, support: Any, kind: str
) -> tuple[jax.Array, jax.Array]:
    """C51: cross-entropy of the atoms of ``(s, a)`` against the projected target distribution."""
    probs = jax.nn.softmax(at_action(target_next, a_next), axis=-1)
    m = categorical_projection(jnp.asarray(support), probs, batch.reward, batch.discount)
    loss = categorical_loss(at_action(out, batch.action), jax.lax.stop_gradient(m))
    return loss, loss


def qr_loss(
    out: jax.Array, target_next: jax.Array, a_next: jax.Array, batch: rb.Batch, support: Any, kind: str
) -> tuple[jax.Array, jax.Array]:
    """QR-DQN: the quantile Huber loss of ``theta(s, a)`` against ``R + discount theta(s', a')``."""
    target = batch.reward[:, None] + batch.discount[:, None] * at_action(target_next, a_next)
    loss = quantile_huber_loss(at_action(out, batch.action), jax.lax.stop_gradient(target))
    return loss, loss


LOSSES: dict[str, Loss] = {"none": dqn_loss, "c51": c51_loss, "qr": qr_loss}
"""``DQNConfig.distributional`` -> its loss."""
