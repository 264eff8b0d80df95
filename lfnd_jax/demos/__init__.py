"""Demonstrations: sets of (s, a, r) trajectories, the shipped ones, and how new ones are made.

`lfnd_jax.demos.dataset` holds the set itself (`Demonstrations`, `load_demos`, `save_demos`,
`describe`, `digest`, `returns_to_go`, `instances`, `collect`, ...); its names are importable
from here and load on first use (PEP 562), so `python -m lfnd_jax.demos` checks its options before jax is imported.
`generate` builds noisy sets from an expert and a noise source, `__main__` is the CLI, and
`train_experts` trains the policies the shipped sets come from.
"""

from __future__ import annotations

from pathlib import Path

from lfnd_jax import lazy
from lfnd_jax.config import ENV_NAMES, TEST_ENV_NAMES, ConfigError

DATA_DIR = Path(__file__).parents[1] / "data" / "demos"
POLICY_DIR = Path(__file__).parents[1] / "data" / "policies"
NOISE_MODELS = ("immature", "gaussian", "random")

_DATASET_NAMES = (
    "REQUIRED",
    "DemoInstances",
    "Demonstrations",
    "check",
    "collect",
    "describe",
    "digest",
    "instances",
    "load_demos",
    "returns_to_go",
    "sample",
    "save_demos",
    "stack",
)


class DemoError(ConfigError):
    """A demonstration set that cannot be used; the message names the source and the field."""


def demo_file(name_or_path: str | Path) -> Path:
    """The file `demos=NAME_OR_PATH` names: a path that exists, else an env's shipped set
    (`DemoError` if neither is there). Needs no jax, so the CLI checks it first."""
    path = Path(name_or_path)
    if path.exists():
        return path
    if str(name_or_path) not in ENV_NAMES + TEST_ENV_NAMES:
        raise DemoError(f"demos '{name_or_path}' is neither a file nor an env name ({', '.join(ENV_NAMES)})")
    path = DATA_DIR / f"{name_or_path}.npz"
    if not path.exists():
        pending = "" if str(name_or_path) in TEST_ENV_NAMES else " yet"  # a test env never ships one
        raise DemoError(
            f"no shipped demonstration set for env '{name_or_path}'{pending} (looked for {path}); "
            "pass demos=PATH to your own .npz, or use method=rl"
        )
    return path


def check_generation(num_trajectories: int, noise_ratio: float, episode_length: int) -> None:
    """Raise `ConfigError` for the first of a set's sizes that is out of range."""
    if num_trajectories < 1:
        raise ConfigError(f"num_trajectories must be >= 1, got {num_trajectories}")
    if not 0.0 <= noise_ratio <= 1.0:
        raise ConfigError(f"noise_ratio must be in [0, 1], got {noise_ratio}")
    if episode_length < 1:
        raise ConfigError(f"episode_length must be >= 1, got {episode_length}")


def check_noise(noise: str, sigma: float) -> None:
    """Raise `ConfigError` for an unknown noise model, or a gaussian one with `sigma` <= 0."""
    if noise not in NOISE_MODELS:
        raise ConfigError(f"unknown noise '{noise}'; valid: {', '.join(NOISE_MODELS)}")
    if noise == "gaussian" and sigma <= 0:
        raise ConfigError(f"sigma must be > 0 for noise=gaussian, got {sigma}")


__getattr__, __dir__ = lazy.exports(__name__, dict.fromkeys(_DATASET_NAMES, "lfnd_jax.demos.dataset"))
