"""Policy and value MLPs (flax.linen): init/apply only, no training logic.

Both take *normalised* observations; `lfnd_jax.normalize` is applied by the caller.
"""

from __future__ import annotations

from typing import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
from flax import struct

from lfnd_jax import normalize as norm
from lfnd_jax.distributions import loc_scale


class MLP(nn.Module):
    hidden_sizes: Sequence[int]
    out_size: int
    activation: Callable = nn.swish

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for size in self.hidden_sizes:
            x = self.activation(nn.Dense(size, kernel_init=nn.initializers.lecun_uniform())(x))
        return nn.Dense(self.out_size, kernel_init=nn.initializers.lecun_uniform())(x)


@struct.dataclass
class Params:
    policy: dict
    value: dict


@struct.dataclass
class Networks:
    """The two networks of an agent; `apply` functions take (params, normaliser, raw obs)."""

    policy: MLP = struct.field(pytree_node=False)
    value: MLP = struct.field(pytree_node=False)
    obs_size: int = struct.field(pytree_node=False)

    def init(self, key: jax.Array) -> Params:
        kp, kv = jax.random.split(key)
        x = jnp.zeros((1, self.obs_size))
        return Params(policy=self.policy.init(kp, x), value=self.value.init(kv, x))

    def dist(self, params: Params, stats: norm.RunningStats, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(loc, scale) of the pre-squash Gaussian at `obs`."""
        return loc_scale(self.policy.apply(params.policy, norm.normalize(stats, obs)))

    def values(self, params: Params, stats: norm.RunningStats, obs: jax.Array) -> jax.Array:
        """V(obs) in the critic's (reward-scaled) units."""
        return self.value.apply(params.value, norm.normalize(stats, obs))[..., 0]


def make_networks(obs_size: int, action_size: int, policy_hidden: Sequence[int], value_hidden: Sequence[int]) -> Networks:
    return Networks(
        policy=MLP(tuple(policy_hidden), 2 * action_size),
        value=MLP(tuple(value_hidden), 1),
        obs_size=obs_size,
    )
