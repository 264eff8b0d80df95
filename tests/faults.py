"""Test-only fault injection: an env wrapper that makes the reward NaN at one step."""

import jax.numpy as jnp
from brax.envs.base import State, Wrapper


class NaNRewardWrapper(Wrapper):
    """The reward of each env's `at`-th step since its reset (1-based) is NaN.

    The step counter lives in `state.info`, which training's auto-reset keeps, so in training it
    counts every step an env has taken: with R rollout steps per env per iteration, `at = R*k + 1`
    poisons iteration k + 1.
    """

    def __init__(self, env, at: int):
        super().__init__(env)
        self.at = at

    def reset(self, rng) -> State:
        state = self.env.reset(rng)
        state.info["fault_clock"] = jnp.zeros((), jnp.int32)
        return state

    def step(self, state: State, action) -> State:
        clock = state.info["fault_clock"] + 1
        state = self.env.step(state, action)
        state.info["fault_clock"] = clock
        return state.replace(reward=jnp.where(clock == self.at, jnp.nan, state.reward))
