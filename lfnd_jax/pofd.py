"""POfD's discriminator (Kang et al. 2018): the network D(s, a), its Adam steps, the reshaped reward.

D takes the normalised observation (the policy's running statistics) and the action in [-1, 1]
(the agent's tanh-squashed action, the demo's recorded one; already bounded and centred, so it
is not rescaled) and outputs a logit; sigmoid(logit) is the probability that the pair is the agent's.
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct

from lfnd_jax import demos as demos_lib
from lfnd_jax import losses
from lfnd_jax import normalize as norm
from lfnd_jax.networks import MLP

Metrics = dict


@struct.dataclass
class Discriminator:
    """D(s, a) as an MLP on [normalised obs, action]; init/apply only."""

    net: MLP = struct.field(pytree_node=False)
    obs_size: int = struct.field(pytree_node=False)
    action_size: int = struct.field(pytree_node=False)

    def init(self, key: jax.Array) -> dict:
        return self.net.init(key, jnp.zeros((1, self.obs_size + self.action_size)))

    def logits(self, params: dict, stats: norm.RunningStats, obs: jax.Array, actions: jax.Array) -> jax.Array:
        """logit D(s, a) for pairs [..., obs], [..., act] -> [...]."""
        x = jnp.concatenate([norm.normalize(stats, obs), actions], axis=-1)
        return self.net.apply(params, x)[..., 0]


def make_discriminator(obs_size: int, action_size: int, hidden_sizes: Sequence[int]) -> Discriminator:
    """A tanh MLP (the GAIL/POfD reference code's discriminator activation) with one logit out."""
    return Discriminator(MLP(tuple(hidden_sizes), 1, activation=nn.tanh), obs_size, action_size)


def update(
    disc: Discriminator,
    params: dict,
    opt_state: optax.OptState,
    optimizer: optax.GradientTransformation,
    stats: norm.RunningStats,
    agent: tuple[jax.Array, jax.Array],
    demos: tuple[jax.Array, jax.Array, jax.Array],
    key: jax.Array,
    num_steps: int,
) -> tuple[dict, optax.OptState, jax.Array]:
    """`num_steps` Adam steps on `losses.discriminator_loss` (a `lax.scan`).

    `agent` = (obs [N, obs], actions [N, act]) is shuffled and cut into `num_steps` minibatches of
    N // num_steps pairs; each is matched by as many demo pairs drawn at random from `demos` =
    (obs, actions, valid) among its valid pairs (a padded set, `demos.DemoInstances`), so the two
    classes weigh the same. Returns (params, opt_state, mean loss over the steps).
    """
    agent_obs, agent_actions = agent
    demo_obs, demo_actions, demo_valid = demos
    perm_key, demo_key = jax.random.split(key)
    size = agent_obs.shape[0] // num_steps
    agent_idx = jax.random.permutation(perm_key, agent_obs.shape[0])[: size * num_steps].reshape(num_steps, size)
    demo_idx = demos_lib.sample(demo_key, (num_steps, size), demo_valid)

    def loss(p, a_idx, d_idx):
        return losses.discriminator_loss(
            disc.logits(p, stats, agent_obs[a_idx], agent_actions[a_idx]),
            disc.logits(p, stats, demo_obs[d_idx], demo_actions[d_idx]),
        )

    def step(carry, idx):
        p, opt_state = carry
        value, grads = jax.value_and_grad(loss)(p, *idx)
        updates, opt_state = optimizer.update(grads, opt_state, p)
        return (optax.apply_updates(p, updates), opt_state), value

    (params, opt_state), values = jax.lax.scan(step, (params, opt_state), (agent_idx, demo_idx))
    return params, opt_state, values.mean()


def reshape_reward(
    disc: Discriminator,
    params: dict,
    stats: norm.RunningStats,
    obs: jax.Array,
    actions: jax.Array,
    reward: jax.Array,
    lam1: float,
) -> tuple[jax.Array, Metrics]:
    """`losses.pofd_reward` of every rollout step ([T, B] arrays); metrics: mean D and mean bonus."""
    logits = disc.logits(params, stats, obs, actions)
    shaped = losses.pofd_reward(reward, logits, lam1)
    return shaped, dict(disc_agent_prob=jax.nn.sigmoid(logits).mean(), pofd_bonus_mean=(shaped - reward).mean())
