"""lfnd_jax: reinforcement learning from noisy demonstrations (LfND, Ning & Huang) in JAX.

The public names below are imported on first use (PEP 562), so `python -m lfnd_jax.train`
can reject a bad override before jax and brax are loaded. Importing the package also keeps
mujoco-mjx's "Failed to import warp" notice off stdout (`lfnd_jax.quiet_warp`).
"""

from __future__ import annotations

from lfnd_jax import lazy, quiet_warp

quiet_warp.install()

_EXPORTS = {
    "ConfigError": "lfnd_jax.config",
    "TrainConfig": "lfnd_jax.config",
    "compose_config": "lfnd_jax.config",
    "Demonstrations": "lfnd_jax.demos",
    "load_demos": "lfnd_jax.demos",
    "returns_to_go": "lfnd_jax.demos",
    "save_demos": "lfnd_jax.demos",
    "make_env": "lfnd_jax.envs",
    "TrainState": "lfnd_jax.trainer",
    "make_train_fn": "lfnd_jax.trainer",
    "make_trainer": "lfnd_jax.trainer",
    "demo_weights": "lfnd_jax.weighting",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy.exports(__name__, _EXPORTS)
