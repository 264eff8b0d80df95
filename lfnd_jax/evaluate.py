"""`python -m lfnd_jax.evaluate RUN_DIR [episodes=N] [checkpoint=STEP] [seed=S]`.

Runs N deterministic episodes (tanh of the policy mean) of a run's final policy, or of the
policy in checkpoint STEP (an iteration number under RUN_DIR/checkpoints), and prints the mean
± std return. A run without a final policy (interrupted) is evaluated at its latest checkpoint.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env

from lfnd_jax import checkpoint, compile_cache
from lfnd_jax import config as config_lib
from lfnd_jax import normalize as norm
from lfnd_jax.demos import DemoError, collect
from lfnd_jax.envs import make_env
from lfnd_jax.networks import policy_mlp
from lfnd_jax.policy_io import Policy, load_policy


def parse_args(argv: list, options: dict) -> tuple[Path, dict]:
    """`RUN_DIR key=value ...` with `options` mapping each allowed key to its default (its type
    converts the value); raises `ConfigError` on anything else."""
    positional = [a for a in argv if "=" not in a]
    if len(positional) != 1:
        raise config_lib.ConfigError(f"expected one RUN_DIR and key=value options ({', '.join(options)}), got: {' '.join(argv) or 'nothing'}")
    values = dict(options)
    for arg in argv:
        if "=" in arg:
            key, value = arg.split("=", 1)
            if key not in options:
                raise config_lib.ConfigError(f"unknown option '{key}'; valid: {', '.join(options)}")
            try:
                values[key] = type(options[key])(value) if options[key] is not None else int(value)
            except ValueError:
                raise config_lib.ConfigError(f"{key}: cannot read '{value}'") from None
    return Path(positional[0]), values


def load_run_policy(run_dir: Path, step: Optional[int] = None) -> tuple[Policy, config_lib.TrainConfig, Env, str]:
    """A run's policy (final, or checkpoint `step`), its config, its env and where it came from."""
    cfg = config_lib.load_run_config(run_dir)
    env = make_env(cfg.env.name, cfg.env.backend)
    final = run_dir / "final_policy.msgpack"
    if step is None and final.is_file():
        return load_policy(final), cfg, env, str(final)
    step, raw = checkpoint.restore_raw(run_dir, step)
    hidden = config_lib.schedule(cfg).policy_hidden_sizes
    stats = norm.RunningStats(**{k: jnp.asarray(v) for k, v in raw["normalizer"].items()})
    params = jax.tree.map(jnp.asarray, raw["params"]["policy"])
    policy = Policy(policy_mlp(hidden, env.action_size, cfg.algo.policy_scale), params, stats, {"checkpoint": step})
    return policy, cfg, env, str(checkpoint.directory(run_dir) / str(step))


def episode_returns(env: Env, policy: Policy, episode_length: int, episodes: int, seed: int) -> np.ndarray:
    """Undiscounted returns of `episodes` deterministic episodes (each to its first done)."""
    return collect(env, policy.act_fn(deterministic=True), jax.random.PRNGKey(seed), episodes, episode_length).returns()


def main(argv: Optional[list] = None) -> int:
    """CLI entry point; exit code 2 on bad input, with one line on stderr."""
    compile_cache.use_default()
    try:
        run_dir, opts = parse_args(list(sys.argv[1:] if argv is None else argv), {"episodes": 10, "checkpoint": None, "seed": 0})
        if opts["episodes"] < 1:
            raise config_lib.ConfigError(f"episodes must be >= 1, got {opts['episodes']}")
        policy, cfg, env, source = load_run_policy(run_dir, opts["checkpoint"])
        returns = episode_returns(env, policy, config_lib.schedule(cfg).episode_length, opts["episodes"], opts["seed"])
    except (config_lib.ConfigError, DemoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{cfg.env.name} ({cfg.env.backend}), {source}: {len(returns)} deterministic episodes, return {returns.mean():.1f} ± {returns.std():.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
