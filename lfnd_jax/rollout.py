"""Environment-step scan over a batch of envs, and GAE with separate termination/truncation."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State
from flax import struct

from lfnd_jax import distributions as dist
from lfnd_jax.networks import Networks, Params
from lfnd_jax.normalize import RunningStats


@struct.dataclass
class Transition:
    """One step of a batch of envs; a rollout stacks these as [T, B, ...]."""

    obs: jax.Array
    raw_action: jax.Array  # pre-tanh sample u; the env got tanh(u)
    log_prob: jax.Array  # log N(u; loc, scale) under the behaviour policy
    reward: jax.Array  # raw env reward
    done: jax.Array  # episode ended here (termination or time limit)
    truncation: jax.Array  # ended by the time limit only
    next_obs: jax.Array  # the observation reached (before any auto-reset)
    episode_return: jax.Array  # return of the episode so far (complete where done)


def rollout(
    env: Env,
    networks: Networks,
    params: Params,
    stats: RunningStats,
    env_state: State,
    key: jax.Array,
    length: int,
) -> tuple[State, Transition]:
    """`length` steps of the stochastic policy in the batched `env_state` (a `lax.scan`)."""
    step_fn = jax.vmap(env.step)

    def step(state: State, step_key: jax.Array):
        loc, scale = networks.dist(params, stats, state.obs)
        u = dist.sample(step_key, loc, scale)
        nstate = step_fn(state, jnp.tanh(u))
        transition = Transition(
            obs=state.obs,
            raw_action=u,
            log_prob=dist.normal_log_prob(u, loc, scale),
            reward=nstate.reward,
            done=nstate.done,
            truncation=nstate.info["truncation"],
            next_obs=nstate.info["final_obs"],
            episode_return=nstate.info["episode_metrics"]["sum_reward"],
        )
        return nstate, transition

    return jax.lax.scan(step, env_state, jax.random.split(key, length))


def gae(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    dones: jax.Array,
    truncations: jax.Array,
    gamma: float,
    lam: float,
) -> tuple[jax.Array, jax.Array]:
    """Generalised advantage estimates and return targets over time-major [T, ...] arrays.

    `next_values[t]` is V of the state step t reached. A terminated step does not bootstrap; a
    truncated one (time limit) does, from that state; either ends the advantage recursion.
    """
    terminations = dones * (1.0 - truncations)
    deltas = rewards + gamma * (1.0 - terminations) * next_values - values

    def body(acc, x):
        delta, done = x
        acc = delta + gamma * lam * (1.0 - done) * acc
        return acc, acc

    _, advantages = jax.lax.scan(body, jnp.zeros_like(values[0]), (deltas, dones), reverse=True)
    return advantages, advantages + values
