"""Per-instance demonstration weights (the paper's Eqs. 5-7) and how well they find the noise."""

from __future__ import annotations

from typing import Any, Optional, Union

import jax
import jax.numpy as jnp
from flax import struct

from lfnd_jax.config import WEIGHTINGS, ConfigError
from lfnd_jax.losses import masked_mean


@struct.dataclass
class WeightSpec:
    """A weight form and its delta as arrays: data, not program, so runs that differ only in
    their weighting (LfND's forms, LfND-noW) train in one `vmap`-ed program."""

    form: jax.Array  # int32 index into config.WEIGHTINGS
    delta: jax.Array  # float32, the linear form's delta


def form_index(form: str) -> int:
    """`form`'s index in `config.WEIGHTINGS` (`ConfigError` naming the option if unknown)."""
    if form not in WEIGHTINGS:
        raise ConfigError(f"unknown method.weighting '{form}'; valid: {', '.join(WEIGHTINGS)}")
    return WEIGHTINGS.index(form)


def weight_spec(form: str, delta: float) -> WeightSpec:
    return WeightSpec(jnp.int32(form_index(form)), jnp.float32(delta))


def method_form(method: Any) -> str:
    """The weight form a joint method's config (`MethodConfig`) trains with: LfND-noW's is
    `uniform` whatever `method.weighting` says."""
    return "uniform" if method.name == "lfnd_now" else method.weighting


def demo_weights(q: jax.Array, v: jax.Array, form: Union[str, jax.Array], delta: Union[float, jax.Array] = 10.0) -> jax.Array:
    """w from the gain g = Q_sigma(s, a*) - V_pi(s), both in raw reward units; no gradient.

    - `one_zero` (Eq. 5): w = 1{g >= 0}
    - `linear`   (Eq. 6): w = max(g / delta, 0)
    - `log`      (Eq. 7): w = log(max(g, 1))
    - `uniform`  (LfND-noW): w = 1

    `form` is a name or its index in `config.WEIGHTINGS` (a traced one too); `delta` may be traced.
    """
    g = jax.lax.stop_gradient(q - v)
    by_form = ((g >= 0).astype(g.dtype), jnp.maximum(g / delta, 0.0), jnp.log(jnp.maximum(g, 1.0)), jnp.ones_like(g))
    return by_form[form_index(form)] if isinstance(form, str) else jnp.stack(by_form)[form]


def unit_mean(w: jax.Array, valid: jax.Array) -> jax.Array:
    """`w` divided by its mean over the valid instances: the same ranking of the demonstrations at
    LfND-noW's scale (mean 1), so the demo term weighs as much as LfND-noW's whatever the
    rewards' units (beyond the paper; `method.unit_mean_weights`). All-zero weights stay 0."""
    mean = masked_mean(w, valid)  # NaN for a set without valid instances: then 0, as for all-zero w
    return jnp.where(mean > 0, w / jnp.where(mean > 0, mean, 1.0), 0.0)


def bootstrap_truncated(demos: Any, v: jax.Array, gamma: float) -> jax.Array:
    """The Q of a set's instances (`DemoInstances`), those of time-limit-truncated trajectories
    with the critic's estimate of what lies past the cut (an option beyond the paper, whose Q
    stops at the demo's end); `v` is V at every instance, in raw reward units like Q.

    The state after a trajectory's last step is not recorded, so its last reward is replaced by
    V(s_{n-1}) ~ r_{n-1} + gamma V(s_n): Q_j + gamma^(n-1-j) (V(s_{n-1}) - r_{n-1}), where
    r_{n-1} is the last instance's own Q (each trajectory's instances are contiguous, in order).
    """
    q, steps_left = demos.q, demos.steps_left
    last = jnp.arange(q.shape[0]) + steps_left
    tail = jnp.power(jnp.float32(gamma), steps_left.astype(jnp.float32)) * (v[last] - q[last])
    return q + jnp.where(demos.truncated[demos.traj_index] & demos.valid, tail, 0.0)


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
