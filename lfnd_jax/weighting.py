"""Per-instance demonstration weights (the paper's Eqs. 5-7) and how well they find the noise."""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp

from lfnd_jax.config import WEIGHTINGS, ConfigError


def demo_weights(q: jax.Array, v: jax.Array, form: str, delta: float = 10.0) -> jax.Array:
    """w from the gain g = Q_sigma(s, a*) - V_pi(s), both in raw reward units; no gradient.

    - `one_zero` (Eq. 5): w = 1{g >= 0}
    - `linear`   (Eq. 6): w = max(g / delta, 0)
    - `log`      (Eq. 7): w = log(max(g, 1))
    - `uniform`  (LfND-noW): w = 1
    """
    g = jax.lax.stop_gradient(q - v)
    if form == "one_zero":
        return (g >= 0).astype(g.dtype)
    if form == "linear":
        return jnp.maximum(g / delta, 0.0)
    if form == "log":
        return jnp.log(jnp.maximum(g, 1.0))
    if form == "uniform":
        return jnp.ones_like(g)
    raise ConfigError(f"unknown method.weighting '{form}'; valid: {', '.join(WEIGHTINGS)}")


def trajectory_means(
    w: jax.Array, traj_index: jax.Array, num_trajectories: int, valid: Optional[jax.Array] = None
) -> jax.Array:
    """Mean instance weight of each demo trajectory ([M] weights -> [N]); with `valid`, over the
    valid instances only (a padded set's). A trajectory without instances gets 0."""
    valid = jnp.ones(w.shape, bool) if valid is None else valid
    total = jax.ops.segment_sum(jnp.where(valid, w, 0.0), traj_index, num_segments=num_trajectories)
    count = jax.ops.segment_sum(valid.astype(w.dtype), traj_index, num_segments=num_trajectories)
    return total / jnp.maximum(count, 1.0)


def auroc(scores: jax.Array, positive: jax.Array) -> jax.Array:
    """Area under the ROC curve of `scores` for the boolean labels `positive` (ties count 1/2).

    NaN when either class is empty. Scores and labels may both be traced (a demo set passed at
    run time carries its labels as an array).
    """
    positive = jnp.asarray(positive, bool)
    pairs = positive[:, None] & ~positive[None, :]  # (positive i, negative j)
    diff = scores[:, None] - scores[None, :]
    wins = jnp.where(pairs, (diff > 0) + 0.5 * (diff == 0), 0.0)
    count = jnp.sum(pairs)
    return jnp.where(count > 0, jnp.sum(wins) / jnp.maximum(count, 1), jnp.nan).astype(jnp.float32)
