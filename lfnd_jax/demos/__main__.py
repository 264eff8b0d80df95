"""`python -m lfnd_jax.demos env=walker2d num_trajectories=10 noise_ratio=0.5 seed=0 out=FILE`.

Rolls out the expert and the noise source (by default the env's shipped expert and immature
policies in `lfnd_jax/data/policies/<env>/`) and writes a demo `.npz` (`lfnd_jax/data/DEMOS.md`,
File format) whose `meta` records the sources, the noise model and the seed. The options are
checked before jax and the env are loaded, so a typo is reported in well under a second.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, fields
from typing import Optional

from lfnd_jax import compile_cache
from lfnd_jax.config import ConfigError, check_env, default_backend, omegaconf_message
from lfnd_jax.demos import POLICY_DIR, DemoError, check_generation, check_noise


@dataclass
class DemosConfig:
    env: str = "walker2d"
    backend: Optional[str] = None  # None: mjx (jax for the test env cartpole)
    num_trajectories: int = 10
    noise_ratio: float = 0.5
    noise: str = "immature"  # immature | gaussian | random
    sigma: float = 0.3  # std of the gaussian noise model, in action units
    seed: int = 0
    stochastic: bool = False  # sample the policies' actions; default: tanh of the mean, as evaluated
    episode_length: int = 1000
    expert: Optional[str] = None  # policy file; None: lfnd_jax/data/policies/<env>/expert.msgpack
    immature: Optional[str] = None  # policy file; None: .../<env>/immature.msgpack
    out: Optional[str] = None  # None: ./<env>_demos.npz


def check_options(cfg: DemosConfig) -> None:
    """Raise `ConfigError` for the first option out of range; needs no jax."""
    check_env(cfg.env, cfg.backend or default_backend(cfg.env), "backend")
    check_generation(cfg.num_trajectories, cfg.noise_ratio, cfg.episode_length)
    check_noise(cfg.noise, cfg.sigma)


def make_demos(cfg: DemosConfig):
    """Build the set `cfg` describes and write it; returns (demos, path)."""
    import jax

    from lfnd_jax.demos import save_demos
    from lfnd_jax.demos.generate import generate, noise_source
    from lfnd_jax.envs import make_env
    from lfnd_jax.policy_io import load_policy

    check_options(cfg)
    backend = cfg.backend or default_backend(cfg.env)
    env = make_env(cfg.env, backend)
    expert = load_policy(cfg.expert or POLICY_DIR / cfg.env / "expert.msgpack")
    immature = None
    if cfg.noise == "immature":
        immature = load_policy(cfg.immature or POLICY_DIR / cfg.env / "immature.msgpack")
    for name, policy in (("expert", expert), ("immature", immature)):
        if policy is not None and (policy.meta["obs_size"], policy.meta["action_size"]) != (env.observation_size, env.action_size):
            raise DemoError(
                f"{name} policy was trained for obs/action sizes {policy.meta['obs_size']}/{policy.meta['action_size']}, "
                f"env {cfg.env} has {env.observation_size}/{env.action_size}"
            )
    noisy = noise_source(cfg.noise, expert, immature, cfg.sigma, env.action_size, cfg.stochastic)
    meta = dict(
        env=cfg.env,
        backend=backend,
        obs_size=env.observation_size,
        action_size=env.action_size,
        episode_length=cfg.episode_length,
        noise=cfg.noise,
        sigma=cfg.sigma if cfg.noise == "gaussian" else None,
        seed=cfg.seed,
        stochastic=cfg.stochastic,
        expert=expert.meta,
        immature=None if immature is None else immature.meta,
    )
    demos = generate(
        env, expert.act_fn(deterministic=not cfg.stochastic), noisy, cfg.num_trajectories, cfg.noise_ratio, jax.random.PRNGKey(cfg.seed), cfg.episode_length, meta
    )
    path = save_demos(demos, cfg.out or f"{cfg.env}_demos.npz")
    return demos, path


def parse(args: list[str]) -> DemosConfig:
    """The options composed as Hydra composes the trainer's (`key=value`, `null`), then checked;
    a `ConfigError` of one line for the first bad one."""
    from hydra import compose, initialize
    from hydra.core.config_store import ConfigStore
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    flags = [a for a in args if a.startswith("-")]
    if flags:
        raise ConfigError(f"unknown flag {flags[0]}: the options are key=value (--help lists them)")
    ConfigStore.instance().store(name="demos_schema", node=DemosConfig)
    GlobalHydra.instance().clear()
    try:
        with initialize(config_path=None, version_base="1.3"):
            cfg = OmegaConf.to_object(compose(config_name="demos_schema", overrides=args))
    except (HydraException, OmegaConfBaseException) as err:
        raise ConfigError(omegaconf_message(err, f"options: {', '.join(f.name for f in fields(DemosConfig))}")) from None
    check_options(cfg)
    return cfg


def main(argv: Optional[list] = None) -> int:
    """CLI entry point; exit code 2 on bad input (one line on stderr)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if {"-h", "--help"} & set(args):
        print(__doc__.strip())
        print("\noptions (key=value) and their defaults:")
        for f in fields(DemosConfig):
            print(f"  {f.name}={f.default}")
        return 0
    try:
        cfg = parse(args)
        compile_cache.use_default()
        demos, path = make_demos(cfg)
    except (ConfigError, DemoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    returns = demos.returns()
    for i, (r, n, noisy) in enumerate(zip(returns, demos.lengths, demos.noisy)):
        print(f"trajectory {i}: return {r:.1f}, length {n}, {'noisy' if noisy else 'clean'}")
    print(f"wrote {path} ({demos.num_trajectories} trajectories, {int(demos.noisy.sum())} noisy)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
