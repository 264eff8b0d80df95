"""Per-instance demonstration weights (the paper's Eqs. 5-7) and how well they find the noise."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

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


def trajectory_means(w: jax.Array, traj_index: np.ndarray, num_trajectories: int) -> jax.Array:
    """Mean instance weight of each demo trajectory ([M] weights -> [N])."""
    total = jax.ops.segment_sum(w, traj_index, num_segments=num_trajectories)
    count = np.bincount(traj_index, minlength=num_trajectories)
    return total / np.maximum(count, 1)


def auroc(scores: jax.Array, positive: np.ndarray) -> jax.Array:
    """Area under the ROC curve of `scores` for the boolean labels `positive` (ties count 1/2).

    NaN when either class is empty. Labels are host constants, scores may be traced.
    """
    positive = np.asarray(positive, bool)
    if positive.all() or not positive.any():
        return jnp.asarray(jnp.nan, jnp.float32)
    pos, neg = scores[positive], scores[~positive]
    diff = pos[:, None] - neg[None, :]
    return jnp.mean((diff > 0) + 0.5 * (diff == 0))
