"""Noisy demonstration sets from an expert and a noise source (the paper's Section 4.1 setting).

`num_trajectories` episodes, of which `round(noise_ratio * num_trajectories)` — at positions
drawn from the seed — come from the noise source: the immature policy (the paper's), the
expert's actions plus Gaussian noise, or uniform random actions. The `noisy` flags record which.
"""

from __future__ import annotations

from typing import Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np

from lfnd_jax.config import ConfigError
from lfnd_jax.demos import Demonstrations, check_generation, check_noise, collect
from lfnd_jax.policy_io import Policy

ActFn = Callable[[jax.Array, jax.Array], jax.Array]


def noise_source(
    noise: str, expert: Policy, immature: Optional[Policy], sigma: float, action_size: int, stochastic: bool = False
) -> ActFn:
    """The `(obs, key) -> action` that produces the noisy trajectories."""
    check_noise(noise, sigma)
    if noise == "immature":
        if immature is None:
            raise ConfigError("noise=immature needs an immature policy (immature=PATH)")
        return immature.act_fn(deterministic=not stochastic)
    if noise == "gaussian":
        mean = expert.act_fn(deterministic=True)
        return lambda obs, key: jnp.clip(mean(obs, key) + sigma * jax.random.normal(key, (action_size,)), -1.0, 1.0)
    return lambda obs, key: jax.random.uniform(key, (action_size,), minval=-1.0, maxval=1.0)


def generate(
    env,
    expert: ActFn,
    noisy: ActFn,
    num_trajectories: int,
    noise_ratio: float,
    key: jax.Array,
    episode_length: int,
    meta: Optional[dict] = None,
) -> Demonstrations:
    """Roll out clean and noisy trajectories and interleave them by seeded random flags."""
    check_generation(num_trajectories, noise_ratio, episode_length)
    num_noisy = int(round(noise_ratio * num_trajectories))
    k_flags, k_clean, k_noisy = jax.random.split(key, 3)
    flags = np.zeros(num_trajectories, bool)
    flags[np.asarray(jax.random.permutation(k_flags, num_trajectories))[:num_noisy]] = True
    parts = {}
    if num_noisy < num_trajectories:
        parts[False] = collect(env, expert, k_clean, num_trajectories - num_noisy, episode_length)
    if num_noisy > 0:
        parts[True] = collect(env, noisy, k_noisy, num_noisy, episode_length)
    order = {False: iter(range(num_trajectories)), True: iter(range(num_trajectories))}
    picks = [(flag, next(order[flag])) for flag in flags]
    take = lambda field: np.stack([getattr(parts[f], field)[i] for f, i in picks])
    demos = Demonstrations.from_arrays(
        take("observations"), take("actions"), take("rewards"), lengths=take("lengths"), noisy=flags, source="generate"
    )
    returns = demos.returns()
    full_meta = dict(meta or {})
    full_meta.update(
        num_trajectories=num_trajectories,
        noise_ratio=noise_ratio,
        trajectory_returns=[float(r) for r in returns],
        trajectory_lengths=[int(n) for n in demos.lengths],
    )
    return demos.replace(meta=full_meta)
