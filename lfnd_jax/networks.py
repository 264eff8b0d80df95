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
from lfnd_jax.config import POLICY_SCALES, AlgoConfig
from lfnd_jax.distributions import loc_scale


class MLP(nn.Module):
    """Dense layers with `activation` between them. With `constant_outputs = k`, the last k of the
    `out_size` outputs are learned constants, the same for every input: the policy's
    state-independent scale (`policy_mlp`); k = 0 has no such parameter, so the two kinds of
    policy file differ only by it."""

    hidden_sizes: Sequence[int]
    out_size: int
    activation: Callable = nn.swish
    constant_outputs: int = 0

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for size in self.hidden_sizes:
            x = self.activation(nn.Dense(size, kernel_init=nn.initializers.lecun_uniform())(x))
        out = nn.Dense(self.out_size - self.constant_outputs, kernel_init=nn.initializers.lecun_uniform())(x)
        if not self.constant_outputs:
            return out
        constant = self.param("constant_outputs", nn.initializers.zeros, (self.constant_outputs,))
        return jnp.concatenate([out, jnp.broadcast_to(constant, out.shape[:-1] + constant.shape)], axis=-1)


def policy_mlp(hidden_sizes: Sequence[int], action_size: int, scale: str) -> MLP:
    """The policy network: [..., 2 * action_size] outputs, the pre-squash Gaussian's loc then its
    raw scale (`distributions.loc_scale`). `scale="learned"` (OpenAI baselines', the default):
    one learned vector for every state, so no state, however far from the observation
    statistics, gets a tiny scale and a huge demo NLL (`experiments/results/
    table_inverted_pendulum_ppo_cpu_20261217/`). `"state"` (brax's): the raw scale is an output
    of the network, like the loc."""
    if scale not in POLICY_SCALES:
        raise ValueError(f"unknown policy scale '{scale}'; valid: {', '.join(POLICY_SCALES)}")
    return MLP(tuple(hidden_sizes), 2 * action_size, constant_outputs=action_size if scale == "learned" else 0)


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


def make_networks(
    obs_size: int,
    action_size: int,
    policy_hidden: Sequence[int],
    value_hidden: Sequence[int],
    policy_scale: str = AlgoConfig.policy_scale,
) -> Networks:
    return Networks(
        policy=policy_mlp(policy_hidden, action_size, policy_scale),
        value=MLP(tuple(value_hidden), 1),
        obs_size=obs_size,
    )
