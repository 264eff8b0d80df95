"""`python -m experiments.sweep study=table env=walker2d algo=ppo seeds=5 out=DIR [-- TRAINER_OVERRIDES]`.

Runs the variants of one study on one (env, algo): each variant is all its seeds `vmap`-ed in
one jitted program (seed s is `python -m lfnd_jax.train seed=s` up to float rounding), and
writes `DIR/<env>_<algo>[_nr<ratio>]/<variant>.json` (eval-return curves per seed,
per-evaluation means of the demo-weight metrics, timings, device, git revision, the overrides).
A variant whose file exists is skipped, so a study can be run in pieces that fit a time limit and
resumed. `sweep_groups` is the same on several demo sets (`experiments.noise_ratio`'s ratios):
the demo instances are a run-time argument of the trainer, so each variant trains every set it
has not done yet, times every seed, in one program (`jit(vmap(vmap(train)))` over sets x seeds).

Options (key=value): `study` (table | weighting; which variants), `variants` (comma list to run
a subset, default all of the study's), `env`, `algo`, `seeds` (count, seeds 0..n-1), `out`,
`noise_ratio` (none: the env's shipped set; else a set regenerated from the shipped expert and
immature policies with `demo_seed`, saved beside the results), `policies` (a directory with the
`expert.msgpack` and `immature.msgpack` to regenerate from instead of the shipped ones, e.g.
`lfnd_jax.demos.train_experts`' out), `compile_workers` (how many
variants' programs compile at once, default 6: all of them are compiled before the first
runs), `merge_weightings` (1, the default: variants that differ only in their weighting —
LfND's forms and deltas, LfND-noW — train in one program, their weightings `vmap`-ed as data
like the sets: on a GPU an MJX step takes about as long for a few envs as for thousands, so
they should cost little more than one variant (not yet timed on a GPU); 0: one program per
variant). Everything after `--` goes to
the trainer's config (`size=gpu`, `num_timesteps=5e6`, ...). `python -m experiments.report DIR`
turns the files into the paper's tables and figures.
"""

from __future__ import annotations

import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Callable, NamedTuple, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from lfnd_jax import config as config_lib
from lfnd_jax import demos as demos_lib
from lfnd_jax.demos import POLICY_DIR, DemoError, Demonstrations, load_demos
from lfnd_jax.envs import make_env
from lfnd_jax.provenance import git_revision
from lfnd_jax.trainer import make_trainer
from lfnd_jax.weighting import WeightSpec, method_form, weight_spec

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
    policies: Optional[str] = None  # None: the env's shipped policies (POLICY_DIR/<env>)
    compile_workers: int = 6
    merge_weightings: int = 1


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


def demo_set(cfg: SweepConfig, noise_ratio: Optional[float], env, backend: str, group_dir: Path, episode_length: int) -> Demonstrations:
    """The env's shipped set (`noise_ratio` None), or one regenerated at `noise_ratio` from the
    shipped policies (or `cfg.policies`') with `cfg.demo_seed`, saved in (and reloaded from) `group_dir`."""
    if noise_ratio is None:
        return load_demos(cfg.env, env.observation_size, env.action_size, episode_length)
    from lfnd_jax.demos.__main__ import DemosConfig, make_demos

    path = group_dir / f"demos_nr{noise_ratio:g}_seed{cfg.demo_seed}.npz"
    if path.exists():
        return load_demos(path, env.observation_size, env.action_size, episode_length)
    policies = Path(cfg.policies) if cfg.policies else POLICY_DIR / cfg.env
    demos_cfg = DemosConfig(
        env=cfg.env, backend=backend, noise_ratio=noise_ratio, seed=cfg.demo_seed, episode_length=episode_length,
        expert=str(policies / "expert.msgpack"), immature=str(policies / "immature.msgpack"), out=str(path),
    )
    return make_demos(demos_cfg)[0]


def resolved(overrides: list[str]) -> tuple[config_lib.TrainConfig, config_lib.Schedule]:
    """The size-resolved config of `overrides` and its schedule (validated: `ConfigError` with one
    line naming the option, as the trainer's CLI gives)."""
    train_cfg = config_lib.resolve_size(config_lib.compose_checked(overrides))[0]
    return train_cfg, config_lib.schedule(train_cfg)


class Program(NamedTuple):
    """One variant's whole training as a jitted function and its arguments (keys, stacked sets)."""

    fn: Callable
    args: tuple


def program(
    train_cfg, env, sets: Optional[Sequence[Demonstrations]], seeds: int, weights: Optional[Sequence[WeightSpec]] = None
) -> Program:
    """Seeds 0..n-1 of one config on every demo set, as one program: the sets' instances stacked
    (same N and T) and passed as an argument, `jit(vmap(vmap(train, seeds), sets))`, outputs
    with leading axes [set, seed]; `sets=None` (method=rl) trains the seeds once, as one set
    without demos. `weights` (lfnd, lfnd_now), one per set, is each set's weighting in place of
    the config's, so runs that differ only in their weighting share the program."""
    trainer = make_trainer(train_cfg, env)
    keys = jnp.stack([jax.random.key(s) for s in range(seeds)])
    over_seeds = jax.vmap(trainer.train, in_axes=(0, None, None))
    if sets is None:
        return Program(jax.jit(lambda k: jax.tree.map(lambda x: x[None], over_seeds(k, None, None))), (keys,))
    stacked = demos_lib.stack([trainer.instances(d) for d in sets])
    specs = None if weights is None else jax.tree.map(lambda *x: jnp.stack(x), *weights)
    return Program(jax.jit(jax.vmap(over_seeds, in_axes=(None, 0, None if specs is None else 0))), (keys, stacked, specs))


def weight_spec_of(train_cfg) -> Optional[WeightSpec]:
    """The weighting a joint method's config trains with (None for the other methods)."""
    m = train_cfg.method
    if m.name not in config_lib.JOINT_METHODS:
        return None
    return weight_spec(method_form(m), m.delta)


def program_key(train_cfg) -> str:
    """Configs with equal keys train in one program: equal up to the weighting (form, delta,
    lfnd vs lfnd_now), which is data (`weight_spec_of`)."""
    if train_cfg.method.name not in config_lib.JOINT_METHODS:
        return repr(train_cfg)
    method = replace(train_cfg.method, name="joint", weighting="", delta=0.0)
    return repr(replace(train_cfg, method=method))


def compile_all(programs: Sequence[Program], workers: int) -> list[Callable]:
    """AOT-compile the programs `workers` at a time: tracing holds the GIL but XLA compiles in
    parallel, so a study's variants cost about their tracing plus the longest compile, not the
    sum of their compiles (~1 min each for an MJX env on the GPU). Each result is called as
    `compiled(*program.args)`."""
    with ThreadPoolExecutor(max(1, workers)) as pool:
        return list(pool.map(lambda p: p.fn.lower(*p.args).compile(), programs))


def train_sets(train_cfg, env, sets: Optional[Sequence[Demonstrations]], seeds: int):
    """`program` run: (final states, metrics) on the host, leading axes [set, seed]."""
    fn, args = program(train_cfg, env, sets, seeds)
    return jax.device_get(fn(*args))


def train_seeds(train_cfg, env, demos: Optional[Demonstrations], seeds: int):
    """`train_sets` on one set (None for method=rl): (final states, metrics), leading axis [seed]."""
    return jax.tree.map(lambda x: x[0], train_sets(train_cfg, env, None if demos is None else [demos], seeds))


def run_cli(body: Callable[[], None]) -> int:
    """Run a script's `body`; a user error (config or demo file) is one line on stderr, exit 2."""
    try:
        body()
    except (config_lib.ConfigError, DemoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


def run_variant(compiled: Callable, prog: Program, sched, num_sets: int, seeds: int) -> list[dict]:
    """Run one variant's compiled `program` (all seeds on every set); per set, curves as lists
    [seed][evaluation]. `seconds` is the whole program's run, compile excluded."""
    t = time.time()
    _, metrics = jax.device_get(compiled(*prog.args))
    seconds = time.time() - t
    per_eval = lambda x: np.asarray(x).reshape(seeds, sched.num_evals, sched.iters_per_eval)
    results = []
    for i in range(num_sets):
        iteration, evaluation = (jax.tree.map(lambda x: x[i], metrics[k]) for k in ("iteration", "eval"))
        results.append(dict(
            env_steps=[(e + 1) * sched.iters_per_eval * sched.env_steps_per_iter for e in range(sched.num_evals)],
            eval_return=np.asarray(evaluation["eval_return"]).tolist(),
            eval_return_std=np.asarray(evaluation["eval_return_std"]).tolist(),
            **{k: np.nanmean(per_eval(iteration[k]), axis=2).tolist() for k in ITERATION_STATS if k in iteration},
            seconds=seconds,
            sets_in_program=num_sets,
            env_steps_per_iter=sched.env_steps_per_iter,
            num_iterations=sched.num_iterations,
        ))
    return results


class Group(NamedTuple):
    """One results directory: a demo set (the shipped one, or one noise ratio's) and its variants' files."""

    name: str
    dir: Path
    noise_ratio: Optional[float]
    demos: Demonstrations


def sweep_groups(cfg: SweepConfig, noise_ratios: Sequence[Optional[float]], trainer_overrides: list[str], log=print) -> list[Path]:
    """Every selected variant on the demo set of each noise ratio (None: the env's shipped set),
    one group directory per set; a variant trains the sets whose file is missing in one program
    (without demos, `rl`, trains once and its result is written to each), shared with the
    variants that differ from it only in their weighting (`merge_weightings`). Returns the
    directories."""
    variants = selected(cfg)
    base = [f"env={cfg.env}", f"algo={cfg.algo}", *trainer_overrides]
    configs = {name: resolved(base + own) for name, own in variants.items()}  # all checked before compiling
    first_cfg, first_sched = next(iter(configs.values()))
    env = make_env(cfg.env, first_cfg.env.backend)
    groups = []
    for ratio in noise_ratios:
        name = f"{cfg.env}_{cfg.algo}" + ("" if ratio is None else f"_nr{ratio:g}")
        group_dir = Path(cfg.out) / name
        group_dir.mkdir(parents=True, exist_ok=True)
        groups.append(Group(name, group_dir, ratio, demo_set(cfg, ratio, env, first_cfg.env.backend, group_dir, first_sched.episode_length)))
    buckets: dict[str, list[tuple[str, Group]]] = {}  # program key -> (variant, group) pairs to train
    for name, (train_cfg, sched) in configs.items():
        for g in groups:
            if (g.dir / f"{name}.json").exists():
                log(f"{g.name}/{name}: done before, skipped")
            else:
                key = program_key(train_cfg) if cfg.merge_weightings else name
                buckets.setdefault(key, []).append((name, g))
    plans = []
    for runs in buckets.values():
        train_cfg, sched = configs[runs[0][0]]
        if train_cfg.method.name not in config_lib.DEMO_METHODS:
            plans.append((runs, sched, False, program(train_cfg, env, None, cfg.seeds)))
            continue
        joint = train_cfg.method.name in config_lib.JOINT_METHODS
        weights = [weight_spec_of(configs[name][0]) for name, _ in runs] if joint else None
        plans.append((runs, sched, True, program(train_cfg, env, [g.demos for _, g in runs], cfg.seeds, weights)))
    t = time.time()
    compiled = compile_all([plan[-1] for plan in plans], cfg.compile_workers)
    compile_seconds = time.time() - t
    if plans:
        log(f"compiled {len(plans)} program(s), {cfg.compile_workers} at a time, in {compile_seconds:.1f} s")
    for (runs, sched, uses_demos, prog), fn in zip(plans, compiled):
        results = run_variant(fn, prog, sched, len(runs) if uses_demos else 1, cfg.seeds)
        in_program = list(dict.fromkeys(name for name, _ in runs))
        for (name, g), result in zip(runs, results if uses_demos else results * len(runs)):
            returns, noisy = g.demos.returns(), g.demos.noisy
            result = dict(
                result, variant=name, study=cfg.study, env=cfg.env, algo=cfg.algo, seeds=list(range(cfg.seeds)),
                compile_seconds=compile_seconds, programs_compiled_together=len(plans), variants_in_program=in_program,
                overrides=base + variants[name], noise_ratio=g.noise_ratio, device=jax.devices()[0].device_kind,
                git=git_revision(), demo_return_mean=float(returns.mean()),
                demo_return_clean=float(returns[~noisy].mean()) if (~noisy).any() else None,
                demo_return_noisy=float(returns[noisy].mean()) if noisy.any() else None,
            )
            path = g.dir / f"{name}.json"
            tmp = path.with_suffix(".json.tmp")
            tmp.write_text(json.dumps(result))
            tmp.replace(path)
            final = np.asarray(result["eval_return"])[:, -1]
            log(
                f"{g.name}/{name}: {cfg.seeds} seeds in {result['seconds']:.1f} s (compile excluded; "
                f"{result['sets_in_program']} set(s) of {', '.join(in_program)} in the program), "
                f"final eval {final.mean():.1f} ± {final.std():.1f}"
            )
    return [g.dir for g in groups]


def sweep(cfg: SweepConfig, trainer_overrides: list[str], log=print) -> Path:
    """Run every selected variant not done yet on `cfg.noise_ratio`'s set; return the group directory."""
    return sweep_groups(cfg, [cfg.noise_ratio], trainer_overrides, log)[0]


def main(argv: Optional[list] = None) -> int:
    return run_cli(lambda: sweep(*parse(list(sys.argv[1:] if argv is None else argv))))


if __name__ == "__main__":
    sys.exit(main())
