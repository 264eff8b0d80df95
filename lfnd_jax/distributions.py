"""Tanh-squashed diagonal Gaussian: the policy's action distribution.

The policy samples a pre-squash `u ~ N(loc, scale)` and acts with `a = tanh(u)`. Because tanh is
a bijection, KL divergences between two such policies equal those of the underlying Gaussians.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

MIN_STD = 1e-3
ACTION_CLIP_EPS = 1e-6  # demo actions are clipped into (-1 + eps, 1 - eps) before arctanh


def loc_scale(logits: jax.Array, min_std: float = MIN_STD) -> tuple[jax.Array, jax.Array]:
    """Split network output [..., 2*act] into loc and a positive scale (softplus + min_std)."""
    loc, raw = jnp.split(logits, 2, axis=-1)
    return loc, jax.nn.softplus(raw) + min_std


def normal_log_prob(u: jax.Array, loc: jax.Array, scale: jax.Array) -> jax.Array:
    """log N(u; loc, scale), summed over the action dimension."""
    z = (u - loc) / scale
    return jnp.sum(-0.5 * z**2 - jnp.log(scale) - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def tanh_log_det_jacobian(u: jax.Array) -> jax.Array:
    """log |d tanh(u) / du| = log(1 - tanh(u)^2), summed, in a form stable for large |u|."""
    return jnp.sum(2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u)), axis=-1)


def log_prob(action: jax.Array, loc: jax.Array, scale: jax.Array, eps: float = ACTION_CLIP_EPS) -> jax.Array:
    """log pi(a | s) of a squashed action a in [-1, 1] (e.g. a demo action), clipped off +-1."""
    u = jnp.arctanh(jnp.clip(action, -1.0 + eps, 1.0 - eps))
    return normal_log_prob(u, loc, scale) - tanh_log_det_jacobian(u)


def demo_log_prob(action: jax.Array, loc: jax.Array, scale: jax.Array, fits_scale: bool) -> jax.Array:
    """`log_prob` of a demo action inside a demo loss. With `fits_scale` false the scale enters as
    a constant, so the loss moves the mean only: the NLL of deterministic demo actions (tanh of the
    expert's mean) is lowest as the scale goes to its floor, which ends the agent's exploration."""
    return log_prob(action, loc, scale if fits_scale else jax.lax.stop_gradient(scale))


def sample(key: jax.Array, loc: jax.Array, scale: jax.Array) -> jax.Array:
    """A pre-squash sample u; the env action is tanh(u)."""
    return loc + scale * jax.random.normal(key, loc.shape, loc.dtype)


def entropy(scale: jax.Array) -> jax.Array:
    """Entropy of the pre-squash Gaussian (the usual PPO bonus; the squash term is left out)."""
    return jnp.sum(0.5 + 0.5 * jnp.log(2 * jnp.pi) + jnp.log(scale), axis=-1)


def kl(loc0: jax.Array, scale0: jax.Array, loc1: jax.Array, scale1: jax.Array) -> jax.Array:
    """KL(pi0 || pi1) for two tanh-Gaussians (equal to the Gaussians' KL), summed."""
    return jnp.sum(
        jnp.log(scale1 / scale0) + (scale0**2 + (loc0 - loc1) ** 2) / (2 * scale1**2) - 0.5, axis=-1
    )
