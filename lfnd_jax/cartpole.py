"""`cartpole`: a pure-JAX cart-pole with the interface of brax's `inverted_pendulum`.

A CPU smoke/test env, not one of the paper's: the CPU test suite is compile-bound, and tracing
brax's `generalized` pipeline is most of the cost of a small training program (the 2-seed
`method=rl` program traces in ~2 s and compiles in ~8 s here vs ~14 s and ~22 s on brax's
inverted_pendulum, 2-core CPU). Same observation `[cart x, pole angle, cart vel, angular vel]`,
action (1, in [-1, 1], scaled to +-300 N: brax's gear 100 x ctrlrange 3), reward (1 per step),
termination (|angle| > 0.2), reset noise (uniform +-0.01) and step (0.02 s x 2 substeps) as
brax's; the dynamics are the classic cart-pole equations (Barto, Sutton & Anderson 1983) with
brax's masses (cart 10.5 kg, pole 5 kg, half length 0.3 m) and its slider range (+-1 m, where
the cart stops). The observation is the whole physical state, so `pipeline_state` is `None`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State

DT, SUBSTEPS, GRAVITY = 0.02, 2, 9.81
CART_MASS, POLE_MASS, HALF_LENGTH, MAX_FORCE, SLIDER_RANGE = 10.5, 5.0, 0.3, 300.0, 1.0


def substep(s: jax.Array, force: jax.Array) -> jax.Array:
    """One semi-implicit Euler step of `s = [x, angle, x vel, angular vel]` under `force` (N)."""
    x, th, xd, thd = s
    sin, cos = jnp.sin(th), jnp.cos(th)
    total = CART_MASS + POLE_MASS
    temp = (force + POLE_MASS * HALF_LENGTH * thd**2 * sin) / total
    thdd = (GRAVITY * sin - cos * temp) / (HALF_LENGTH * (4.0 / 3.0 - POLE_MASS * cos**2 / total))
    xdd = temp - POLE_MASS * HALF_LENGTH * thdd * cos / total
    xd, thd = xd + DT * xdd, thd + DT * thdd
    x, th = x + DT * xd, th + DT * thd
    at_limit = jnp.abs(x) > SLIDER_RANGE
    return jnp.stack([jnp.clip(x, -SLIDER_RANGE, SLIDER_RANGE), th, jnp.where(at_limit, 0.0, xd), thd])


class CartPole(Env):
    """Balance a pole on a cart for as long as possible (brax `Env`, unbatched)."""

    def reset(self, rng: jax.Array) -> State:
        k1, k2 = jax.random.split(rng)
        q = jax.random.uniform(k1, (2,), minval=-0.01, maxval=0.01)
        qd = jax.random.uniform(k2, (2,), minval=-0.01, maxval=0.01)
        zero = jnp.zeros(())
        return State(None, jnp.concatenate([q, qd]), zero, zero, {}, {"time_out": zero})

    def step(self, state: State, action: jax.Array) -> State:
        force = MAX_FORCE * jnp.clip(action[0], -1.0, 1.0)
        obs = state.obs
        for _ in range(SUBSTEPS):
            obs = substep(obs, force)
        done = jnp.where(jnp.abs(obs[1]) > 0.2, 1.0, 0.0)
        return state.replace(obs=obs, reward=jnp.ones(()), done=done, info={**state.info, "time_out": done})

    @property
    def observation_size(self) -> int:
        return 4

    @property
    def action_size(self) -> int:
        return 1

    @property
    def backend(self) -> str:
        return "jax"
