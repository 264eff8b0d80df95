"""`python -m experiments.report DIR`: the paper's tables and figures from `experiments.sweep` results.

For every group `DIR/<env>_<algo>[_nr<ratio>]/` of variant files, writes `DIR/<group>.png` (mean
eval-return curve ± std over seeds per variant, with the demos' average return as a line: the
paper's "Performance comparison" figures) and `DIR/report.md` with two tables in the paper's
layout, groups as rows and variants as columns: Table 1, the mean eval return over the learning
curve, and Table 2, the max eval return, each mean ± std over seeds; the best mean per row is
bold, and a † marks a run that the sweep's time budget (`time_budget_s` or `deadline_s`) stopped
before its last evaluation. Each group that is one of the paper's cells (`<env>_<algo>` on the
shipped set) also gets the paper's figures beside ours (`experiments.paper_tables`), with the
leader of each table among the variants run, the paper's and ours.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from experiments.options import STUDIES
from experiments.paper_tables import PAPER
from lfnd_jax.files import save_figure, write_atomic


def load_result(path: Path) -> dict:
    """One `experiments.sweep` variant file; a `ValueError` naming the file for anything else."""
    try:
        result = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{path}: unreadable ({err})") from None
    missing = [k for k in ("variant", "eval_return", "env_steps", "seeds") if not isinstance(result, dict) or k not in result]
    if missing:
        raise ValueError(f"{path}: not an experiments.sweep result (no {', '.join(missing)}); keep other files out of the group folders")
    return result


# Columns in the studies' order (Table 1-2's, then the weighting study's); other names after, sorted.
VARIANT_RANK = {name: i for i, name in enumerate(dict.fromkeys(name for study in STUDIES.values() for name in study))}


def variant_order(variants) -> list[str]:
    """`variants` (names) in `VARIANT_RANK`'s order, unknown names after it, sorted (not the
    files' times, which a copy or a checkout changes)."""
    return sorted(variants, key=lambda v: (VARIANT_RANK.get(v, len(VARIANT_RANK)), v))


def result_files(group_dir: Path) -> list[Path]:
    """A group folder's variant files: its `*.json` but the records of its regenerated demo sets
    (`demos_*.json`, written by `experiments.programs.demo_set`)."""
    return sorted(p for p in group_dir.glob("*.json") if not p.name.startswith("demos_"))


def load_group(group_dir: Path) -> dict[str, dict]:
    """The variant files of one group, by variant name, in `variant_order`."""
    results = {r["variant"]: r for r in map(load_result, result_files(group_dir))}
    return {v: results[v] for v in variant_order(results)}


class DuplicateResult(ValueError):
    """A variant found in two of the group folders that together hold one group."""


def merged_group(group_dirs: list[Path]) -> dict[str, tuple[Path, dict]]:
    """Variant -> (its file, its result) over the group folders that together hold one group (a
    table cell or a noise ratio run in pieces), in `variant_order`; `DuplicateResult`
    naming both files of a variant found twice (which of the two counts would be a guess)."""
    found: dict[str, tuple[Path, dict]] = {}
    for group_dir in group_dirs:
        for path in result_files(group_dir):
            result = load_result(path)
            variant = result["variant"]
            if variant in found:
                raise DuplicateResult(f"{variant} is in both {found[variant][0]} and {path}")
            found[variant] = (path, result)
    return {v: found[v] for v in variant_order(found)}


def statistics(result: dict) -> dict[str, np.ndarray]:
    """Per seed: mean over the curve (Table 1), max (Table 2) and final eval return."""
    curves = np.asarray(result["eval_return"])
    return dict(mean=curves.mean(axis=1), max=curves.max(axis=1), final=curves[:, -1])


def seed_cell(values: np.ndarray, result: dict, bold: bool = False) -> str:
    """`mean ± std` of per-seed `values` (bold for a row's best), then † if the sweep's time
    budget stopped `result`'s run before its last evaluation."""
    cell = f"{values.mean():.1f} ± {values.std():.1f}"
    return (f"**{cell}**" if bold else cell) + (" †" if result.get("stopped_early") else "")


def table(groups: dict[str, dict[str, dict]], stat: str) -> str:
    """Markdown: one row per group, one column per variant, `mean ± std` over seeds."""
    variants = list(dict.fromkeys(v for g in groups.values() for v in g))
    lines = ["| env, algo | " + " | ".join(variants) + " |", "|---" * (len(variants) + 1) + "|"]
    for name, group in groups.items():
        values = {v: statistics(r)[stat] for v, r in group.items()}
        best = max(values, key=lambda v: values[v].mean()) if values else None
        cells = []
        for v in variants:
            if v not in values:
                cells.append("–")
                continue
            cells.append(seed_cell(values[v], group[v], bold=v == best))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def beside_the_paper(groups: dict[str, dict[str, dict]]) -> str:
    """Markdown: for each group that is a cell of the paper's Tables 1-2, one row per variant the
    paper has (paper mean ± std over its 5 seeds, then ours over our seeds, for both tables) and
    each table's leader among the variants run here, in the paper and in ours; "" if none is."""
    sections = []
    for name, group in groups.items():
        paper = {stat: PAPER[stat].get(name, {}) for stat in ("mean", "max")}
        ran = [v for v in group if v in paper["mean"]]
        if not ran:
            continue
        ours = {v: statistics(group[v]) for v in ran}
        lines = [f"### {name}", "", "| variant | paper mean | ours mean | paper max | ours max |", "|---|---|---|---|---|"]
        for v in ran:
            lines.append(
                f"| {v} | {paper['mean'][v][0]:.2f} ± {paper['mean'][v][1]:.2f} | {seed_cell(ours[v]['mean'], group[v])} | "
                f"{paper['max'][v][0]:.2f} ± {paper['max'][v][1]:.2f} | {seed_cell(ours[v]['max'], group[v])} |"
            )
        leaders = []
        for stat, label in (("mean", "Table 1 (mean)"), ("max", "Table 2 (max)")):
            theirs = max(ran, key=lambda v: paper[stat][v][0])
            mine = max(ran, key=lambda v: ours[v][stat].mean())
            leaders.append(f"{label}: paper {theirs}, ours {mine}")
        lines += ["", f"Leader among the {len(ran)} variants run: " + "; ".join(leaders) + "."]
        sections.append("\n".join(lines))
    return "\n\n".join(sections)


def plot_group(path: Path, name: str, group: dict[str, dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for variant, r in group.items():
        steps, curves = np.asarray(r["env_steps"]), np.asarray(r["eval_return"])
        mean, std = curves.mean(axis=0), curves.std(axis=0)
        ax.plot(steps, mean, label=variant)
        ax.fill_between(steps, mean - std, mean + std, alpha=0.15)
    demo_mean = next(iter(group.values()))["demo_return_mean"]
    ax.axhline(demo_mean, color="k", ls="--", lw=1, label="demos (average)")
    ax.set_xlabel("env steps")
    ax.set_ylabel("eval return")
    ax.set_title(name)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def report(out: Path) -> str:
    """Write the figures and report.md for every group under `out`; return the markdown."""
    groups = {d.name: load_group(d) for d in sorted(out.iterdir()) if d.is_dir()}
    groups = {k: v for k, v in groups.items() if v}
    if not groups:
        raise FileNotFoundError(f"no sweep results under {out}")
    for name, group in groups.items():
        plot_group(out / f"{name}.png", name, group)
    first = next(iter(next(iter(groups.values())).values()))
    seeds = len(first["seeds"])
    devices = sorted({r["device"] for g in groups.values() for r in g.values()})
    revisions = sorted({r["git"] for g in groups.values() for r in g.values()})
    steps = {name: f"{max(r['env_steps'][-1] for r in g.values()):,}" for name, g in groups.items()}
    stopped = [
        f"{name}/{v} {r['env_steps'][-1]:,} ({r['evals_done']} of {r['num_evals']} evaluations)"
        for name, g in groups.items() for v, r in g.items() if r.get("stopped_early")
    ]
    text = (
        f"# Results ({seeds} seeds; device {', '.join(devices)}; git {', '.join(revisions)})\n\n"
        "Env steps per run: " + ", ".join(f"{k} {v}" for k, v in steps.items()) + ".\n\n"
        + ("† stopped by the sweep's time budget, so over a shorter curve: " + ", ".join(stopped) + ".\n\n" if stopped else "")
        + "## Table 1: mean eval return over the learning curve (mean ± std over seeds)\n\n"
        + table(groups, "mean")
        + "\n\n## Table 2: max eval return (mean ± std over seeds)\n\n"
        + table(groups, "max")
        + "\n"
    )
    paper = beside_the_paper(groups)
    if paper:
        text += (
            "\n## Beside the paper's Tables 1-2 (its 5 seeds, 500 iterations of unstated size, MuJoCo; ours as above)\n\n"
            + paper + "\n"
        )
    write_atomic(out / "report.md", text)
    return text


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m experiments.report DIR", file=sys.stderr)
        return 2
    try:
        print(report(Path(argv[0])))
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
