"""One PPO update on the joint LfND objective: epochs x minibatches of Adam (a `lax.scan`)."""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp
import optax
from flax import struct

from lfnd_jax import demos as demos_lib
from lfnd_jax import distributions as dist
from lfnd_jax import losses
from lfnd_jax.networks import Networks, Params
from lfnd_jax.normalize import RunningStats


@struct.dataclass
class Batch:
    """Flat on-policy samples [N, ...] with their advantages and value targets."""

    obs: jax.Array
    raw_action: jax.Array
    log_prob: jax.Array
    advantages: jax.Array
    targets: jax.Array


@struct.dataclass
class DemoBatch:
    """A padded demo set's instances [N*T, ...] (`demos.DemoInstances`) with this iteration's
    weights (0 in the padding) and the mask of the valid ones."""

    obs: jax.Array
    actions: jax.Array
    weights: jax.Array
    valid: jax.Array


@struct.dataclass
class PPOHyper:
    clip_eps: float
    value_cost: float
    entropy_cost: float
    lam: float  # the joint loss's lambda (Eq. 1)
    normalize_advantage: bool = struct.field(pytree_node=False)
    num_epochs: int = struct.field(pytree_node=False)
    num_minibatches: int = struct.field(pytree_node=False)
    demo_batch_size: int = struct.field(pytree_node=False)
    demo_fits_scale: bool = struct.field(pytree_node=False, default=True)  # the demo NLL's gradient reaches the policy's scale


def loss_fn(
    params: Params,
    networks: Networks,
    stats: RunningStats,
    hp: PPOHyper,
    mb: Batch,
    demo_mb: Optional[DemoBatch],
):
    """l = l_d + lambda * (PPO surrogate - entropy bonus) + value loss.

    The critic is a separate network, so its loss is added unscaled: lambda trades the policy's
    two objectives off against each other (Eq. 1), not the critic's fit.
    """
    # One policy pass over the agent's minibatch and the demo minibatch together: the same
    # numbers as two passes, at half the kernel launches (what a small MLP's step costs on a GPU).
    n = mb.obs.shape[0]
    demo_obs = () if demo_mb is None else (demo_mb.obs,)
    all_loc, all_scale = networks.dist(params, stats, jnp.concatenate([mb.obs, *demo_obs]))
    loc, scale = all_loc[:n], all_scale[:n]
    log_prob = dist.normal_log_prob(mb.raw_action, loc, scale)
    adv = losses.normalize_advantages(mb.advantages) if hp.normalize_advantage else mb.advantages
    policy_loss, clip_frac, approx_kl = losses.ppo_clip_loss(log_prob, mb.log_prob, adv, hp.clip_eps)
    entropy = jnp.mean(dist.entropy(scale))
    env_loss = policy_loss - hp.entropy_cost * entropy
    v_loss = losses.value_loss(networks.values(params, stats, mb.obs), mb.targets)
    if demo_mb is None:
        demo_loss = jnp.zeros(())
    else:
        demo_log_prob = dist.demo_log_prob(demo_mb.actions, all_loc[n:], all_scale[n:], hp.demo_fits_scale)
        demo_loss = losses.bc_loss(demo_log_prob, demo_mb.weights, demo_mb.valid)
    total = losses.joint_loss(demo_loss, env_loss, hp.lam) + hp.value_cost * v_loss
    metrics = dict(
        loss_total=total,
        loss_policy=policy_loss,
        loss_value=v_loss,
        loss_entropy=entropy,
        loss_demo=demo_loss,
        approx_kl=approx_kl,
        clip_frac=clip_frac,
    )
    return total, metrics


def shuffled_minibatches(key: jax.Array, batch: Batch, num_minibatches: int) -> Batch:
    """A random permutation of the samples, cut into [num_minibatches, size, ...] (remainder dropped)."""
    n = batch.obs.shape[0]
    size = n // num_minibatches
    perm = jax.random.permutation(key, n)[: size * num_minibatches]
    return jax.tree.map(lambda x: x[perm].reshape((num_minibatches, size) + x.shape[1:]), batch)


def update(
    params: Params,
    opt_state: optax.OptState,
    optimizer: optax.GradientTransformation,
    networks: Networks,
    stats: RunningStats,
    hp: PPOHyper,
    batch: Batch,
    demos: Optional[DemoBatch],
    key: jax.Array,
):
    """`num_epochs` passes of shuffled minibatches; each minibatch also draws `demo_batch_size`
    of the valid demo instances (uniformly, with replacement).

    Returns (params, opt_state, metrics averaged over all minibatch steps).
    """
    grad_fn = jax.grad(loss_fn, has_aux=True)

    def sgd_step(carry, xs):
        params, opt_state = carry
        mb, demo_idx = xs
        demo_mb = None if demos is None else jax.tree.map(lambda x: x[demo_idx], demos)
        grads, metrics = grad_fn(params, networks, stats, hp, mb, demo_mb)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), metrics

    def epoch(carry, epoch_key):
        perm_key, demo_key = jax.random.split(epoch_key)
        minibatches = shuffled_minibatches(perm_key, batch, hp.num_minibatches)
        shape = (hp.num_minibatches, hp.demo_batch_size)
        demo_idx = jnp.zeros(shape, jnp.int32) if demos is None else demos_lib.sample(demo_key, shape, demos.valid)
        return jax.lax.scan(sgd_step, carry, (minibatches, demo_idx))

    (params, opt_state), metrics = jax.lax.scan(epoch, (params, opt_state), jax.random.split(key, hp.num_epochs))
    return params, opt_state, jax.tree.map(jnp.mean, metrics)
