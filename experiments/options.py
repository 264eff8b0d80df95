"""The experiment CLIs' options: `key=value` parsing, the studies' variants and their trainer configs.

Imports neither jax nor brax (only `lfnd_jax.config`, Hydra and OmegaConf), so the CLIs check
every option, the trainer's overrides after `--` too, before they import the training code
(`experiments.programs`): a typo costs about half a second, not the seconds jax's import takes.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, fields
from typing import Any, Callable, NamedTuple, Optional

from lfnd_jax import config as config_lib
from lfnd_jax.demos import DemoError
from lfnd_jax.provenance import git_revision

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
    compile_workers: int = 2  # functions compiling at once, in the order the programs need them (programs.compile_all)
    train_while_compiling: Optional[int] = None  # 1: a program trains once its init and chunk have compiled; 0: once all have; none: 1 but on the CPU
    merge_weightings: int = 1
    time_budget_s: Optional[float] = None  # each program's training seconds; None: no limit
    deadline_s: Optional[float] = None  # the sweep's wall seconds from its start; each program gets what is left of it
    eval_reserve_s: float = 60.0  # kept back for the first program's evaluation, then from measured ones (programs.eval_reserve); none starts with less than twice it left (deadline_s)
    evaluate_stopped: int = 1  # 0: a command that another continues: programs the deadline stops are kept, not evaluated (programs.sweep_groups)


class Variant(NamedTuple):
    """One run of a study: its trainer overrides, and the config and schedule they resolve to."""

    overrides: list[str]
    train_cfg: config_lib.TrainConfig
    sched: config_lib.Schedule


SWITCHES = ("evaluate_stopped", "sets_only", "folders")  # the CLIs' 0/1 options, checked by parse_options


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
    if getattr(cfg, "time_budget_s", None) is not None and cfg.time_budget_s <= 0:
        raise config_lib.ConfigError(f"time_budget_s must be > 0 seconds (or none), got {cfg.time_budget_s:g}")
    if getattr(cfg, "deadline_s", None) is not None and cfg.deadline_s <= 0:
        raise config_lib.ConfigError(f"deadline_s must be > 0 seconds (or none), got {cfg.deadline_s:g}")
    if getattr(cfg, "train_while_compiling", None) not in (None, 0, 1):
        raise config_lib.ConfigError(f"train_while_compiling must be 0, 1 or none, got {cfg.train_while_compiling}")
    for switch in SWITCHES:
        if getattr(cfg, switch, 0) not in (0, 1):
            raise config_lib.ConfigError(f"{switch} must be 0 or 1, got {getattr(cfg, switch)}")
    if getattr(cfg, "eval_reserve_s", 0.0) < 0:
        raise config_lib.ConfigError(f"eval_reserve_s must be >= 0 seconds, got {cfg.eval_reserve_s:g}")
    return cfg, trainer


def parse_own_options(argv: list[str], cfg: Any, script: str) -> Any:
    """`parse_options` for a script that trains nothing (`script`, e.g. experiments.stage):
    trainer overrides after `--` are refused, naming it."""
    cfg, trainer = parse_options(argv, cfg)
    if trainer:
        raise config_lib.ConfigError(f"{script} takes no trainer overrides (nothing after --)")
    return cfg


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


def resolved(overrides: list[str]) -> tuple[config_lib.TrainConfig, config_lib.Schedule]:
    """The size-resolved config of `overrides` and its schedule (validated: `ConfigError` with one
    line naming the option, as the trainer's CLI gives)."""
    train_cfg = config_lib.resolve_size(config_lib.compose_checked(overrides))[0]
    return train_cfg, config_lib.schedule(train_cfg)


def override_key(override: str) -> str:
    """The config key a Hydra override sets (`+method.delta=5` -> `method.delta`)."""
    return override.split("=", 1)[0].lstrip("+~")


def _check_no_clash(trainer_overrides: list[str], name: str, own: list[str]) -> None:
    """A `ConfigError` for a trainer override that a variant's own overrides would replace
    (`-- method.delta=20` under the weighting study's linear10, which sets `method.delta=10`)."""
    own_by_key = {override_key(o): o for o in own}
    for override in trainer_overrides:
        mine = own_by_key.get(override_key(override))
        if mine is not None and mine != override:
            raise config_lib.ConfigError(
                f"trainer override {override} would be replaced by variant {name}'s own {mine}: drop it, or leave {name} out (variants=)"
            )


def resolved_variants(env: str, algo: str, trainer_overrides: list[str], variants: dict[str, list[str]]) -> dict[str, Variant]:
    """Each of `variants` (name -> its own overrides) on `env` and `algo` with `trainer_overrides`,
    resolved: all are checked before anything is built (jax is imported only where `size=auto`
    asks it for the device)."""
    base = [f"env={env}", f"algo={algo}", *trainer_overrides]
    out, errors = {}, {}
    for name, own in variants.items():
        _check_no_clash(trainer_overrides, name, own)
        try:
            out[name] = Variant(base + own, *resolved(base + own))
        except config_lib.ConfigError as err:
            errors[name] = err
    if len(errors) == len(variants):  # the same overrides fail for every variant: no name to add
        raise next(iter(errors.values()))
    if errors:  # the trainer overrides clash with some variants' own (a method key another method reads)
        name, err = next(iter(errors.items()))
        raise config_lib.ConfigError(f"variant {name} ({' '.join(variants[name])}): {err}") from None
    return out


def run_cli(body: Callable[[], None]) -> int:
    """Run a script's `body`; a user error (config or demo file) is one line on stderr, exit 2.
    The git revision is fixed first: a commit that lands during a long study does not relabel it."""
    git_revision()
    try:
        body()
    except (config_lib.ConfigError, DemoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0
