"""Loss terms as plain functions of arrays (the paper's Eqs. 1, 2 and 4)."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def ppo_clip_loss(log_prob: jax.Array, old_log_prob: jax.Array, advantages: jax.Array, clip_eps: float):
    """PPO's clipped surrogate (Eq. 4), negated: -E[min(r A, clip(r, 1-eps, 1+eps) A)].

    Returns (loss, fraction of clipped ratios, approximate KL(old || new)).
    """
    log_ratio = log_prob - old_log_prob
    ratio = jnp.exp(log_ratio)
    surrogate = jnp.minimum(ratio * advantages, jnp.clip(ratio, 1 - clip_eps, 1 + clip_eps) * advantages)
    clip_frac = jnp.mean((jnp.abs(ratio - 1) > clip_eps).astype(jnp.float32))
    approx_kl = jnp.mean((ratio - 1) - log_ratio)
    return -jnp.mean(surrogate), clip_frac, approx_kl


def value_loss(values: jax.Array, targets: jax.Array) -> jax.Array:
    """0.5 * mean squared error of the critic against its GAE return targets."""
    return 0.5 * jnp.mean((values - targets) ** 2)


def bc_loss(demo_log_prob: jax.Array, weights: jax.Array) -> jax.Array:
    """Weighted cross-entropy on demo actions (Eq. 2): mean over instances of -w log pi(a*|s).

    The paper writes a plain sum; dividing by the number of instances makes the loss's scale
    independent of how many demonstrations there are, so lambda means the same for any set.
    """
    return jnp.mean(-weights * demo_log_prob)


def joint_loss(demo_loss: jax.Array, env_loss: jax.Array, lam: float) -> jax.Array:
    """The LfND objective (Eq. 1): l = l_d + lambda * l_e."""
    return demo_loss + lam * env_loss


def normalize_advantages(advantages: jax.Array) -> jax.Array:
    return (advantages - advantages.mean()) / (advantages.std() + 1e-8)
