"""Running observation statistics (mean / variance over everything seen), as a pytree."""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp
from flax import struct

STD_MIN, STD_MAX = 1e-6, 1e6


@struct.dataclass
class RunningStats:
    count: jax.Array  # scalar float
    mean: jax.Array  # [obs]
    m2: jax.Array  # [obs], sum of squared deviations from the mean


def init(size: int) -> RunningStats:
    return RunningStats(jnp.zeros(()), jnp.zeros((size,)), jnp.zeros((size,)))


def update(stats: RunningStats, x: jax.Array, mask: Optional[jax.Array] = None) -> RunningStats:
    """Fold a batch [..., obs] in (Chan et al.'s parallel variance update); with `mask` [...],
    only the rows where it is True (a padded demo set's valid instances; at least one)."""
    x = x.reshape(-1, x.shape[-1])
    if mask is None:
        n = jnp.asarray(x.shape[0], jnp.float32)
        batch_mean = x.mean(axis=0)
        batch_m2 = ((x - batch_mean) ** 2).sum(axis=0)
    else:
        keep = mask.reshape(-1, 1)
        n = jnp.sum(keep).astype(jnp.float32)
        batch_mean = jnp.where(keep, x, 0.0).sum(axis=0) / n
        batch_m2 = jnp.where(keep, (x - batch_mean) ** 2, 0.0).sum(axis=0)
    count = stats.count + n
    delta = batch_mean - stats.mean
    mean = stats.mean + delta * n / count
    m2 = stats.m2 + batch_m2 + delta**2 * stats.count * n / count
    return RunningStats(count, mean, m2)


def std(stats: RunningStats) -> jax.Array:
    var = jnp.where(stats.count > 0, stats.m2 / jnp.maximum(stats.count, 1.0), 1.0)
    return jnp.clip(jnp.sqrt(var), STD_MIN, STD_MAX)


def normalize(stats: RunningStats, x: jax.Array) -> jax.Array:
    return (x - stats.mean) / std(stats)
