"""`python -m experiments.sweep study=table env=walker2d algo=ppo seeds=5 out=DIR [-- TRAINER_OVERRIDES]`.

Runs the variants of one study on one (env, algo): each variant is all its seeds `vmap`-ed in
one jitted `train_fn` program (seed s is exactly `python -m lfnd_jax.train seed=s`), and writes
`DIR/<env>_<algo>[_nr<ratio>]/<variant>.json` (eval-return curves per seed, per-evaluation
means of the demo-weight metrics, timings, device, git revision, the overrides). A variant whose
file exists is skipped, so a study can be run in pieces that fit a time limit and resumed.

Options (key=value): `study` (table | weighting; which variants), `variants` (comma list to run
a subset, default all of the study's), `env`, `algo`, `seeds` (count, seeds 0..n-1), `out`,
`noise_ratio` (none: the env's shipped set; else a set regenerated from the shipped expert and
immature policies with `demo_seed`, saved beside the results). Everything after `--` goes to
the trainer's config (`size=gpu`, `num_timesteps=5e6`, ...). `python -m experiments.report DIR`
turns the files into the paper's tables and figures.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np

from lfnd_jax import config as config_lib
from lfnd_jax.demos import POLICY_DIR, DemoError, Demonstrations, load_demos
from lfnd_jax.envs import make_env
from lfnd_jax.provenance import git_revision
from lfnd_jax.trainer import make_train_fn

# The paper's Table 1-2 columns and its weighting study (Section 4.4), as trainer overrides.
STUDIES = {
    "table": {
        "rl": ["method=rl"],
        "lfnd_now": ["method=lfnd_now"],
        "il": ["method=il"],
        "lba": ["method=lba"],
        "pofd": ["method=pofd"],
        "lfnd": ["method=lfnd", "method.weighting=linear", "method.delta=10"],
    },
    "weighting": {
        "rl": ["method=rl"],
        "one_zero": ["method=lfnd", "method.weighting=one_zero"],
        "linear10": ["method=lfnd", "method.weighting=linear", "method.delta=10"],
        "linear20": ["method=lfnd", "method.weighting=linear", "method.delta=20"],
        "log": ["method=lfnd", "method.weighting=log"],
    },
}
ITERATION_STATS = ("train_episode_return", "demo_weight_mean", "demo_weight_pos_frac", "demo_auroc")


@dataclass
class SweepConfig:
    study: str = "table"
    variants: Optional[str] = None
    env: str = "walker2d"
    algo: str = "ppo"
    seeds: int = 5
    out: str = "experiments/results/sweeps"
    noise_ratio: Optional[float] = None
    demo_seed: int = 0


def parse_options(argv: list[str], cfg: Any) -> tuple[Any, list[str]]:
    """Fill the dataclass `cfg` from key=value options; everything after `--` is the trainer's."""
    own, trainer = (argv[: argv.index("--")], argv[argv.index("--") + 1 :]) if "--" in argv else (argv, [])
    types = {f.name: f.type for f in fields(cfg)}
    for arg in own:
        key, sep, value = arg.partition("=")
        if not sep or key not in types:
            raise config_lib.ConfigError(f"unknown option '{arg}'; valid: {', '.join(types)} (trainer overrides go after --)")
        kind = types[key].replace("Optional[", "").rstrip("]")
        try:
            setattr(cfg, key, None if value in ("", "none", "null") else {"int": int, "float": float}.get(kind, str)(value))
        except ValueError:
            raise config_lib.ConfigError(f"option {key}: '{value}' is not {'an integer' if kind == 'int' else 'a number'}") from None
    if getattr(cfg, "seeds", 1) < 1:
        raise config_lib.ConfigError(f"seeds must be >= 1, got {cfg.seeds}")
    return cfg, trainer


def parse(argv: list[str]) -> tuple[SweepConfig, list[str]]:
    """The sweep's options, then `--` and the trainer's overrides."""
    cfg, trainer = parse_options(argv, SweepConfig())
    if cfg.study not in STUDIES:
        raise config_lib.ConfigError(f"unknown study '{cfg.study}'; valid: {', '.join(STUDIES)}")
    return cfg, trainer


def selected(cfg: SweepConfig) -> dict[str, list[str]]:
    """The study's variants, or the `variants=` subset of them, in the study's order."""
    study = STUDIES[cfg.study]
    if cfg.variants is None:
        return study
    names = cfg.variants.split(",")
    unknown = [n for n in names if n not in study]
    if unknown:
        raise config_lib.ConfigError(f"unknown variant(s) {', '.join(unknown)} of study {cfg.study}; valid: {', '.join(study)}")
    return {n: study[n] for n in study if n in names}


def demo_set(cfg: SweepConfig, env, backend: str, group_dir: Path, episode_length: int) -> Demonstrations:
    """The env's shipped set, or one regenerated at `noise_ratio` from the shipped policies."""
    if cfg.noise_ratio is None:
        return load_demos(cfg.env, env.observation_size, env.action_size, episode_length)
    from lfnd_jax.demos.__main__ import DemosConfig, make_demos

    path = group_dir / f"demos_nr{cfg.noise_ratio:g}_seed{cfg.demo_seed}.npz"
    if path.exists():
        return load_demos(path, env.observation_size, env.action_size, episode_length)
    policies = POLICY_DIR / cfg.env
    demos_cfg = DemosConfig(
        env=cfg.env, backend=backend, noise_ratio=cfg.noise_ratio, seed=cfg.demo_seed, episode_length=episode_length,
        expert=str(policies / "expert.msgpack"), immature=str(policies / "immature.msgpack"), out=str(path),
    )
    return make_demos(demos_cfg)[0]


def resolved(overrides: list[str]) -> tuple[config_lib.TrainConfig, config_lib.Schedule]:
    """The size-resolved config of `overrides` and its schedule (validated)."""
    train_cfg = config_lib.resolve_size(config_lib.to_train_config(config_lib.compose_config(overrides)))[0]
    return train_cfg, config_lib.schedule(train_cfg)


def train_seeds(train_cfg, env, demos: Optional[Demonstrations], seeds: int):
    """Seeds 0..n-1 of one config, `vmap`-ed in one jitted `train_fn`: (final states, metrics) on the host."""
    train_fn = jax.jit(jax.vmap(make_train_fn(train_cfg, env, demos)))
    state, metrics = train_fn(jnp.stack([jax.random.key(s) for s in range(seeds)]))
    return jax.device_get(state), jax.device_get(metrics)


def run_cli(body: Callable[[], None]) -> int:
    """Run a script's `body`; a user error (config or demo file) is one line on stderr, exit 2."""
    try:
        body()
    except (config_lib.ConfigError, DemoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


def run_variant(train_cfg, sched, env, demos: Optional[Demonstrations], seeds: int) -> dict:
    """All seeds of one variant in one program; curves as lists [seed][evaluation]."""
    t = time.time()
    _, metrics = train_seeds(train_cfg, env, demos, seeds)
    seconds = time.time() - t
    per_eval = lambda x: np.asarray(x).reshape(seeds, sched.num_evals, sched.iters_per_eval)
    iteration = metrics["iteration"]
    return dict(
        env_steps=[(e + 1) * sched.iters_per_eval * sched.env_steps_per_iter for e in range(sched.num_evals)],
        eval_return=np.asarray(metrics["eval"]["eval_return"]).tolist(),
        eval_return_std=np.asarray(metrics["eval"]["eval_return_std"]).tolist(),
        **{k: np.nanmean(per_eval(iteration[k]), axis=2).tolist() for k in ITERATION_STATS if k in iteration},
        seconds=seconds,
        env_steps_per_iter=sched.env_steps_per_iter,
        num_iterations=sched.num_iterations,
    )


def sweep(cfg: SweepConfig, trainer_overrides: list[str], log=print) -> Path:
    """Run every selected variant not done yet; return the group directory."""
    variants = selected(cfg)
    group = f"{cfg.env}_{cfg.algo}" + ("" if cfg.noise_ratio is None else f"_nr{cfg.noise_ratio:g}")
    group_dir = Path(cfg.out) / group
    group_dir.mkdir(parents=True, exist_ok=True)
    base = [f"env={cfg.env}", f"algo={cfg.algo}", *trainer_overrides]
    configs = {name: resolved(base + own) for name, own in variants.items()}  # all checked before compiling
    first_cfg, first_sched = next(iter(configs.values()))
    env = make_env(cfg.env, first_cfg.env.backend)
    demos = demo_set(cfg, env, first_cfg.env.backend, group_dir, first_sched.episode_length)
    returns = demos.returns()
    for name, (train_cfg, sched) in configs.items():
        path = group_dir / f"{name}.json"
        if path.exists():
            log(f"{group}/{name}: done before, skipped")
            continue
        uses_demos = train_cfg.method.name in config_lib.DEMO_METHODS
        result = run_variant(train_cfg, sched, env, demos if uses_demos else None, cfg.seeds)
        result.update(
            variant=name, study=cfg.study, env=cfg.env, algo=cfg.algo, seeds=list(range(cfg.seeds)),
            overrides=base + variants[name], noise_ratio=cfg.noise_ratio, device=jax.devices()[0].device_kind,
            git=git_revision(), demo_return_mean=float(returns.mean()),
            demo_return_clean=float(returns[~demos.noisy].mean()) if (~demos.noisy).any() else None,
            demo_return_noisy=float(returns[demos.noisy].mean()) if demos.noisy.any() else None,
        )
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(result))
        tmp.replace(path)
        final = np.asarray(result["eval_return"])[:, -1]
        log(f"{group}/{name}: {cfg.seeds} seeds in {result['seconds']:.1f} s (compile included), final eval {final.mean():.1f} ± {final.std():.1f}")
    return group_dir


def main(argv: Optional[list] = None) -> int:
    return run_cli(lambda: sweep(*parse(list(sys.argv[1:] if argv is None else argv))))


if __name__ == "__main__":
    sys.exit(main())
