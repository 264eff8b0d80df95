"""lfnd_jax: reinforcement learning from noisy demonstrations (LfND, Ning & Huang) in JAX."""

from lfnd_jax.config import ConfigError, TrainConfig, compose_config
from lfnd_jax.demos import Demonstrations, load_demos, returns_to_go, save_demos
from lfnd_jax.envs import make_env
from lfnd_jax.trainer import TrainState, make_train_fn, make_trainer
from lfnd_jax.weighting import demo_weights

__all__ = [
    "ConfigError",
    "Demonstrations",
    "TrainConfig",
    "TrainState",
    "compose_config",
    "demo_weights",
    "load_demos",
    "make_env",
    "make_train_fn",
    "make_trainer",
    "returns_to_go",
    "save_demos",
]
