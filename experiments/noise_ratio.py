"""`python -m experiments.noise_ratio env=walker2d algo=trpo ratios=0,0.1,...,1 seeds=5 out=DIR [-- TRAINER_OVERRIDES]`.

The paper's noise-ratio study (Section 4.2): for each noise ratio, a demo set regenerated from
the env's shipped expert and immature policies (or those in `policies=DIR`; 10 trajectories,
`demo_seed`), and the `table`
study's variants on it (`experiments.programs.sweep_groups`): each variant trains every ratio's set
and every seed in ONE compiled program (the sets share their shape, and the demo instances are
a run-time argument), one group directory per ratio as `experiments.sweep` writes it; resumable
per variant (a rerun trains only the ratios whose file is missing). Then the improvement ratio
of LfND over each other method — LfND's mean eval return over the learning curve divided by the
method's, averaged over seeds — against the noise ratio: `DIR/<env>_<algo>_noise_ratio.{json,md,png}`,
from every variant's file in DIR (those of other processes or runs too);
a ratio where either run was stopped early is marked †, one where the method trained on another
set than LfND's (their `demo_digest`s differ) ‡. `deadline_s` (and `eval_reserve_s`,
`evaluate_stopped`, `train_while_compiling`) as in `experiments.sweep`: each program gets what is left of the
wall-clock deadline and the rest wait for a rerun, so a piece of the study fits a device command.
Every option, the trainer's too, is checked before jax is imported (a typo costs half a second).
`from_dirs=A,B,...` trains nothing: it writes to `out` the comparison of the ratio groups already
in those study folders (a study run in pieces, on other days or cards), naming each ratio's folders.
`sets_only=1` trains nothing either: it generates each ratio's set into `out` and stops, so that
a device command given those folders spends its time training rather than compiling rollouts.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from experiments.report import DuplicateResult, load_group, merged_group, statistics
from experiments.options import STUDIES, SweepConfig, parse_options, resolved_variants, run_cli, selected
from lfnd_jax import config as config_lib
from lfnd_jax.files import save_figure, write_atomic


@dataclass
class NoiseRatioConfig:
    env: str = "walker2d"
    algo: str = "trpo"
    ratios: str = "0,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9,1"
    variants: Optional[str] = None  # a subset of the table study's (the comparison reads every variant's files in out)
    seeds: int = 5
    demo_seed: int = 0
    policies: Optional[str] = None  # None: the env's shipped policies
    out: str = "experiments/results/noise_ratio"
    deadline_s: Optional[float] = None  # as experiments.sweep's: wall seconds from the start for the programs, in turn
    eval_reserve_s: float = 60.0  # kept back for the first program's evaluation, then from measured ones (deadline_s)
    evaluate_stopped: int = 1  # as experiments.sweep's (0: a command that another continues)
    train_while_compiling: Optional[int] = None  # as experiments.sweep's (none: 1 but on the CPU)
    from_dirs: Optional[str] = None  # comma list of study folders: compare their groups into out, train nothing
    sets_only: int = 0  # 1: generate each ratio's set into out (with the trainer overrides of the runs to come) and stop


def compared_methods(groups: dict[float, dict[str, dict]]) -> list[str]:
    """The table variants other than LfND that ran at any ratio, in the table's order."""
    return [v for v in STUDIES["table"] if v != "lfnd" and any(v in g for g in groups.values())]


def improvement_ratios(groups: dict[float, dict[str, dict]]) -> dict[str, list[Optional[float]]]:
    """Per method: mean(LfND's curve mean) / mean(the method's), one value per noise ratio."""
    return {
        method: [
            float(statistics(g["lfnd"])["mean"].mean() / statistics(g[method])["mean"].mean()) if method in g and "lfnd" in g else None
            for g in groups.values()
        ]
        for method in compared_methods(groups)
    }


def stopped_early(groups: dict[float, dict[str, dict]]) -> dict[str, list[bool]]:
    """Per method, per ratio: whether LfND's or the method's run there was stopped by a time
    budget, so that its ratio compares curves of different lengths (marked † in the table)."""
    return {
        method: [any(g.get(v, {}).get("stopped_early", False) for v in ("lfnd", method)) for g in groups.values()]
        for method in compared_methods(groups)
    }


def other_sets(groups: dict[float, dict[str, dict]]) -> dict[str, list[bool]]:
    """Per method, per ratio: whether the method's run there trained on another set than LfND's
    (both results name their set's `demo_digest`, and the two differ), so that its ratio compares
    methods on different demos (marked ‡). A set regenerated on another kind of card can differ
    from the first in its last bits (on 2026-12-24 each halfcheetah set regenerated on the CPU
    differed from its H100 record), and a method trained again later trains on the regenerated
    one. Methods without demos (rl) train on none and are never marked."""
    def differ(g: dict[str, dict], method: str) -> bool:
        digests = [g.get(v, {}).get("demo_digest") for v in ("lfnd", method)]
        return method in config_lib.DEMO_METHODS and None not in digests and digests[0] != digests[1]

    return {method: [differ(g, method) for g in groups.values()] for method in compared_methods(groups)}


def comparison(env: str, algo: str, groups: dict[float, dict[str, dict]]) -> dict:
    """The study's result (what `write` writes): per noise ratio (`groups`' keys, each ratio's
    results by variant), LfND's improvement ratio over each method and the † and ‡ marks."""
    return dict(
        env=env, algo=algo, ratios=list(groups), improvement=improvement_ratios(groups), stopped_early=stopped_early(groups),
        other_set=other_sets(groups),
    )


def collected_groups(env: str, algo: str, dirs: list[Path]) -> tuple[dict[float, dict[str, dict]], dict[float, list[str]]]:
    """Each ratio's results by variant from the `<env>_<algo>_nr<ratio>/` groups of several study
    folders (pieces of the study run on other days or cards), ratios ascending, and each ratio's
    folders. `ConfigError` for a folder without such a group, and for a variant at one ratio in
    two folders (`report.merged_group`)."""
    prefix = f"{env}_{algo}_nr"
    group_dirs: dict[float, list[Path]] = {}
    for folder in dirs:
        if not folder.is_dir():
            raise config_lib.ConfigError(f"from_dirs: {folder} is not a folder")
        found = sorted(p for p in folder.glob(f"{prefix}*") if p.is_dir())
        if not found:
            raise config_lib.ConfigError(f"from_dirs: {folder} has no {prefix}<ratio>/ folder")
        for group_dir in found:
            try:
                ratio = float(group_dir.name[len(prefix):])
            except ValueError:
                raise config_lib.ConfigError(f"from_dirs: {group_dir} is not named {prefix}<ratio>") from None
            group_dirs.setdefault(ratio, []).append(group_dir)
    groups = {}
    for ratio in sorted(group_dirs):
        try:
            groups[ratio] = {variant: result for variant, (_, result) in merged_group(group_dirs[ratio]).items()}
        except DuplicateResult as err:
            raise config_lib.ConfigError(f"from_dirs: {err}: keep one") from None
        except ValueError as err:  # a file there that is not a sweep result
            raise config_lib.ConfigError(f"from_dirs: {err}") from None
    return groups, {ratio: [str(d.parent) for d in group_dirs[ratio]] for ratio in groups}


def collected_comparison(cfg: NoiseRatioConfig, trainer_overrides: list[str]) -> dict:
    """`from_dirs`: the comparison of the folders' groups (`collected_groups`), with each ratio's
    folders as `sources`; nothing trains, so trainer overrides are refused."""
    if trainer_overrides:
        raise config_lib.ConfigError(f"from_dirs compares finished runs; the trainer overrides {' '.join(trainer_overrides)} would change nothing: drop them")
    groups, sources = collected_groups(cfg.env, cfg.algo, [Path(d) for d in cfg.from_dirs.split(",") if d])
    return dict(comparison(cfg.env, cfg.algo, groups), sources={f"{ratio:g}": folders for ratio, folders in sources.items()})


def study_sweep(cfg: NoiseRatioConfig) -> tuple[list[float], SweepConfig]:
    """The noise ratios and the `table`-study sweep that trains on their sets; `ConfigError` for
    `ratios` that are not numbers. `variants` may leave lfnd out: the comparison reads every
    variant's file in `out`, so a process can train a piece of the study (one variant over all
    ratios, in one program) beside another that trains LfND."""
    try:
        ratios = [float(r) for r in cfg.ratios.split(",")]
    except ValueError:
        raise config_lib.ConfigError(f"ratios must be a comma list of numbers, got '{cfg.ratios}'") from None
    sweep_cfg = SweepConfig(
        study="table", variants=cfg.variants, env=cfg.env, algo=cfg.algo, seeds=cfg.seeds, out=cfg.out, demo_seed=cfg.demo_seed,
        policies=cfg.policies, deadline_s=cfg.deadline_s, eval_reserve_s=cfg.eval_reserve_s,
        evaluate_stopped=cfg.evaluate_stopped, train_while_compiling=cfg.train_while_compiling,
    )
    return ratios, sweep_cfg


def noise_ratio_study(cfg: NoiseRatioConfig, trainer_overrides: list[str], log=print) -> dict:
    """Every selected variant on every ratio's set (those not done yet), then LfND's improvement
    ratio over each other method per noise ratio."""
    started = time.time()  # deadline_s counts from here
    ratios, sweep_cfg = study_sweep(cfg)
    variants = resolved_variants(cfg.env, cfg.algo, trainer_overrides, selected(sweep_cfg))
    from experiments.programs import sweep_groups  # jax's import takes seconds: only once every option is checked

    group_dirs = sweep_groups(sweep_cfg, ratios, variants, log, started)
    return comparison(cfg.env, cfg.algo, {ratio: load_group(d) for ratio, d in zip(ratios, group_dirs)})


def study_sets(cfg: NoiseRatioConfig, trainer_overrides: list[str], log=print) -> str:
    """`sets_only`: each ratio's set in its group folder of `out` (`programs.sweep_sets`), one line
    each: its file, mean return and noisy trajectories. The trainer overrides must be those of
    the runs that will train on the sets (the env's backend and episode length make the set)."""
    ratios, sweep_cfg = study_sweep(cfg)
    variants = resolved_variants(cfg.env, cfg.algo, trainer_overrides, selected(sweep_cfg))
    from experiments.programs import sweep_sets  # jax's import takes seconds: only once every option is checked

    return "\n".join(
        f"{path}: mean return {demos.returns().mean():.1f}, {int(demos.noisy.sum())} of {len(demos.noisy)} trajectories noisy"
        for path, demos in sweep_sets(sweep_cfg, ratios, variants, log)
    )


def write(result: dict, out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    name = f"{result['env']}_{result['algo']}_noise_ratio"
    write_atomic(out / f"{name}.json", json.dumps(result))
    ratios = result["ratios"]
    lines = [
        f"# Improvement ratio of LfND over each method, {result['env']}, {result['algo']} (mean eval return over the curve)\n",
        "| method | " + " | ".join(f"{r:g}" for r in ratios) + " |",
        "|---" * (len(ratios) + 1) + "|",
    ]
    fig, ax = plt.subplots(figsize=(6, 4))
    marks, others = result["stopped_early"], result["other_set"]
    for method, values in result["improvement"].items():
        cells = ("–" if v is None else f"{v:.2f}" + " †" * d + " ‡" * o for v, d, o in zip(values, marks[method], others[method]))
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
        known = [(r, v) for r, v in zip(ratios, values) if v is not None]  # a line through the ratios the method ran at
        ax.plot([r for r, _ in known], [v for _, v in known], marker="o", label=f"LfND / {method}")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("noise ratio")
    ax.set_ylabel("improvement ratio")
    ax.set_title(f"{result['env']} · {result['algo']}")
    if result["improvement"]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out / f"{name}.png")
    plt.close(fig)
    if not any(v is not None for values in result["improvement"].values() for v in values):
        lines.append("\nNo ratio has both LfND's run and another method's yet (none started, or a deadline came first): a rerun with the same options trains what is missing.")
    if any(any(d) for d in marks.values()):
        lines.append("\n† LfND's or the method's run at that ratio was stopped by its time budget (`deadline_s`), so the two curves differ in length.")
    if any(any(o) for o in others.values()):
        lines.append("\n‡ the method's run at that ratio trained on another set than LfND's (their results' `demo_digest`s differ: the set was regenerated, e.g. on another kind of card).")
    if "sources" in result:
        lines.append("\nFrom: " + "; ".join(f"{r}: {', '.join(dirs)}" for r, dirs in result["sources"].items()) + ".")
    text = "\n".join(lines) + "\n"
    write_atomic(out / f"{name}.md", text)
    return text


def main(argv: Optional[list] = None) -> int:
    def body() -> None:
        cfg, trainer_overrides = parse_options(list(sys.argv[1:] if argv is None else argv), NoiseRatioConfig())
        if cfg.sets_only:
            if cfg.from_dirs:
                raise config_lib.ConfigError("sets_only generates a study's sets and from_dirs compares finished runs: give one")
            print(study_sets(cfg, trainer_overrides))
            return
        study = collected_comparison if cfg.from_dirs else noise_ratio_study
        print(write(study(cfg, trainer_overrides), Path(cfg.out)))

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
