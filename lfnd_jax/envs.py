"""Brax environments (and the pure-JAX test cartpole) by name, and the wrappers training and
evaluation step them through.

Wrappers act on one (unbatched) environment; callers `jax.vmap` `reset`/`step` over a batch of
keys/states, so the same env also vmaps over seeds.
"""

from __future__ import annotations

import functools
import warnings
from typing import Optional

import jax
import jax.numpy as jnp
from brax import envs as brax_envs
from brax.envs.base import Env, State, Wrapper
from brax.envs.wrappers.training import EpisodeWrapper

from lfnd_jax.cartpole import CartPole
from lfnd_jax.config import check_env, default_backend


def make_env(name: str, backend: Optional[str] = None, **kwargs) -> Env:
    """A Brax env of the paper's set (`ENV_NAMES`) on `backend` (None: MJX), or the pure-JAX
    test env `cartpole` (backend None or `jax`); `ConfigError` for any other pair."""
    backend = backend or default_backend(name)
    check_env(name, backend)
    if name == "cartpole":
        return CartPole(**kwargs)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*not actively being maintained.*")
        return StaticSizes(brax_envs.get_environment(name, backend=backend, **kwargs))


class StaticSizes(Wrapper):
    """The env, with `observation_size` found once by shape inference and kept.

    Brax's property runs an eager `reset` on every access: seconds per call, and on a cold
    compilation cache up to minutes on a CPU (every op compiles on its own); building and
    starting a trainer reads it several times. Everything else passes through unchanged.
    """

    @functools.cached_property
    def observation_size(self):
        obs = jax.eval_shape(self.env.unwrapped.reset, jax.random.PRNGKey(0)).obs
        return obs.shape[-1] if hasattr(obs, "shape") else jax.tree.map(lambda x: x.shape, obs)


class AutoResetWrapper(Wrapper):
    """Reset a finished episode to its env's first state, keeping the pre-reset observation.

    Like brax's wrapper (the reset state is cached at `reset`, so no simulator reset runs inside
    the rollout), but `info['final_obs']` holds the observation the step actually reached, so
    GAE can bootstrap from it on time-limit truncation. Every leaf leaves `step` with a strong
    dtype (Brax's EpisodeWrapper makes `done` and some `info` fields weakly typed), so a state
    fed back into a jitted function matches the one `reset` made and nothing recompiles.
    """

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        state.info["first_pipeline_state"] = state.pipeline_state
        state.info["first_obs"] = state.obs
        state.info["final_obs"] = state.obs
        return state

    def step(self, state: State, action: jax.Array) -> State:
        state.info["steps"] = jnp.where(state.done, 0.0, state.info["steps"])
        state = self.env.step(state.replace(done=jnp.zeros_like(state.done)), action)
        state.info["final_obs"] = state.obs
        done = state.done.astype(bool)
        pick = lambda first, now: jnp.where(done, first, now)
        state = state.replace(
            pipeline_state=jax.tree.map(pick, state.info["first_pipeline_state"], state.pipeline_state),
            obs=pick(state.info["first_obs"], state.obs),
        )
        return jax.tree.map(lambda x: jax.lax.convert_element_type(x, x.dtype), state)


def training_env(env: Env, episode_length: int, action_repeat: int = 1) -> Env:
    """Episode limit (truncation flag in `info['truncation']`) + auto-reset, unbatched."""
    return AutoResetWrapper(EpisodeWrapper(env, episode_length, action_repeat))


def eval_env(env: Env, episode_length: int, action_repeat: int = 1) -> Env:
    """Episode limit, no auto-reset: an evaluation episode ends at its first `done`."""
    return EpisodeWrapper(env, episode_length, action_repeat)
