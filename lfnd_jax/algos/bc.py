"""Behaviour cloning: Adam steps on the unweighted demo NLL (IL's update, LbA's pre-training)."""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp
import optax

from lfnd_jax import demos as demos_lib
from lfnd_jax import distributions as dist
from lfnd_jax import losses
from lfnd_jax.networks import Networks, Params
from lfnd_jax.normalize import RunningStats


def demo_nll(
    params: Params,
    networks: Networks,
    stats: RunningStats,
    obs: jax.Array,
    actions: jax.Array,
    valid: Optional[jax.Array] = None,
    fits_scale: bool = True,
) -> jax.Array:
    """`losses.imitation_loss` of the policy on the demo pairs (obs [M, obs], actions [M, act] in
    [-1, 1]); with `valid` [M], over the valid pairs of a padded set only; `fits_scale` as in
    `distributions.demo_log_prob`."""
    loc, scale = networks.dist(params, stats, obs)
    return losses.imitation_loss(dist.demo_log_prob(actions, loc, scale, fits_scale), valid)


def update(
    params: Params,
    opt_state: optax.OptState,
    optimizer: optax.GradientTransformation,
    networks: Networks,
    stats: RunningStats,
    obs: jax.Array,
    actions: jax.Array,
    valid: jax.Array,
    key: jax.Array,
    num_steps: int,
    batch_size: int,
    fits_scale: bool = True,
) -> tuple[Params, optax.OptState, jax.Array]:
    """`num_steps` Adam steps (a `lax.scan`), each on `batch_size` demo pairs drawn with replacement
    among the valid ones (`valid`: the mask of a padded set, `demos.DemoInstances`).

    `optimizer` and `opt_state` cover the policy params only; the critic is left as it is.
    `fits_scale` false: the NLL moves the policy's mean only (`distributions.demo_log_prob`).
    Returns (params, opt_state, mean NLL over the steps' minibatches; NaN when num_steps is 0).
    """

    def loss(policy, idx):
        return demo_nll(params.replace(policy=policy), networks, stats, obs[idx], actions[idx], fits_scale=fits_scale)

    def step(carry, step_key):
        policy, opt_state = carry
        idx = demos_lib.sample(step_key, (batch_size,), valid)
        value, grads = jax.value_and_grad(loss)(policy, idx)
        updates, opt_state = optimizer.update(grads, opt_state, policy)
        return (optax.apply_updates(policy, updates), opt_state), value

    (policy, opt_state), nll = jax.lax.scan(step, (params.policy, opt_state), jax.random.split(key, num_steps))
    return params.replace(policy=policy), opt_state, jnp.mean(nll)
