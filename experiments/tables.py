"""`python -m experiments.tables [RESULTS_DIR]`: the paper's Tables 1-2 over every cell, from the committed runs.

Each (env, algo) cell of the table study ran in pieces, over several device commands and
sessions, so its six methods' result files lie in one or more results folders.
`RESULTS_DIR/tables.json` (default `experiments/results/`) names them: `{"<env>_<algo>": [group
folder, ...]}`, each folder relative to RESULTS_DIR and holding `experiments.sweep` variant
files (`<variant>.json`). This writes `RESULTS_DIR/tables.md`: Table 1 (mean eval return over
the learning curve) and Table 2 (max), one row per cell and one column per method, mean ± std
over seeds (`experiments.report`'s tables: the row's best in bold, † for a run stopped early, –
for a method not run yet); where LfND ranks in each cell, in the paper and in ours; each cell's
figures beside the paper's; and where every cell's files came from (folder, card, git
revision). And `RESULTS_DIR/tables/<cell>.png`, each cell's learning curves with all its methods
(the paper's "Performance comparison" figures; a folder's own PNG shows only that folder's). A method found in two of a cell's folders is an error naming both files (which run is
the cell's must be chosen in `tables.json`, not by the order of a listing), as is a result of
another env or algo than its cell's.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from experiments.paper_tables import PAPER
from experiments.report import DuplicateResult, beside_the_paper, merged_group, plot_group, statistics, table
from lfnd_jax.files import write_atomic

MANIFEST = "tables.json"


def load_cells(results_dir: Path) -> tuple[dict[str, dict[str, dict]], dict[str, dict[str, Path]]]:
    """(cell -> variant -> result, in `report.variant_order`; cell -> variant -> its file) from
    `results_dir/tables.json`; `ValueError` naming the file or folder that is wrong."""
    manifest = results_dir / MANIFEST
    try:
        cells = json.loads(manifest.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"{manifest}: unreadable ({err})") from None
    if not isinstance(cells, dict) or not all(isinstance(v, list) and all(isinstance(f, str) for f in v) for v in cells.values()):
        raise ValueError(f"{manifest}: not a mapping of cell names to lists of folders")
    groups, files = {}, {}
    for cell, folders in cells.items():
        group_dirs = [results_dir / folder for folder in folders]
        for group_dir in group_dirs:
            if not group_dir.is_dir():
                raise ValueError(f"{manifest}: cell {cell}: no folder {group_dir}")
        try:
            found = merged_group(group_dirs)
        except DuplicateResult as err:
            raise ValueError(f"{manifest}: cell {cell}: {err}; list only one") from None
        for path, result in found.values():
            if "env" in result and f"{result['env']}_{result['algo']}" != cell:
                raise ValueError(f"{path}: a result of {result['env']}_{result['algo']}, listed for cell {cell}")
        files[cell] = {v: path for v, (path, _) in found.items()}
        groups[cell] = {v: result for v, (_, result) in found.items()}
    return groups, files


def rank(values: dict[str, float], variant: str) -> str:
    """`variant`'s place among `values` (1 = highest), as "k of n", with the number of others at
    the same value ("1 of 6, level with 4": inverted_pendulum's maxes are all 1,000); "–" if it
    has none."""
    if variant not in values:
        return "–"
    place = sorted(values.values(), reverse=True).index(values[variant]) + 1
    level = sum(v == values[variant] for v in values.values()) - 1
    return f"{place} of {len(values)}" + (f", level with {level}" if level else "")


def lfnd_ranks(groups: dict[str, dict[str, dict]]) -> str:
    """Markdown: per cell, LfND's place on each table among the methods run, in the paper (among
    the same methods) and in ours, and the count of cells that LfND leads."""
    lines = ["| cell | methods run | Table 1: paper | Table 1: ours | Table 2: paper | Table 2: ours |", "|---|---|---|---|---|---|"]
    leads = {"paper": [0, 0], "ours": [0, 0]}  # cells where LfND alone is first, per table
    for cell, group in groups.items():
        ran = [v for v in group if v in PAPER["mean"].get(cell, {})]
        row = [cell, str(len(ran))]
        for i, stat in enumerate(("mean", "max")):
            paper = {v: PAPER[stat][cell][v][0] for v in ran}
            ours = {v: float(np.mean(statistics(group[v])[stat])) for v in ran}
            row += [rank(paper, "lfnd"), rank(ours, "lfnd")]
            for name, values in (("paper", paper), ("ours", ours)):
                leads[name][i] += rank(values, "lfnd") == f"1 of {len(values)}"
        lines.append("| " + " | ".join(row) + " |")
    summary = (
        f"LfND alone first among the methods run: Table 1 in {leads['paper'][0]} of {len(groups)} cells in the paper, "
        f"{leads['ours'][0]} in ours; Table 2 in {leads['paper'][1]} in the paper, {leads['ours'][1]} in ours."
    )
    return "\n".join(lines) + "\n\n" + summary


def sources(groups: dict[str, dict[str, dict]], files: dict[str, dict[str, Path]], results_dir: Path) -> str:
    """Markdown: per cell and method, the file, card, git revision, seeds and env steps."""
    lines = ["| cell | method | file | device | git | seeds | env steps |", "|---|---|---|---|---|---|---|"]
    for cell, group in groups.items():
        for v, r in group.items():
            lines.append(
                f"| {cell} | {v} | `{files[cell][v].relative_to(results_dir)}` | {r.get('device', '?')} | {r.get('git', '?')} | "
                f"{len(r['seeds'])} | {r['env_steps'][-1]:,} |"
            )
    return "\n".join(lines)


def markdown(groups: dict[str, dict[str, dict]], files: dict[str, dict[str, Path]], results_dir: Path) -> str:
    """`tables.md` of the cells `load_cells` gave."""
    if not groups:
        raise ValueError(f"{results_dir / MANIFEST}: lists no cells")
    complete = sum(c in PAPER["mean"] and set(PAPER["mean"][c]) <= set(g) for c, g in groups.items())
    return (
        f"# The paper's Tables 1-2: our cells ({complete} of {len(groups)} with all of the paper's methods)\n\n"
        f"Written by `python -m experiments.tables` from the files that `{MANIFEST}` beside it lists (their "
        "cards and revisions are in the last section); edit that list, not this file.\n\n"
        "Each cell's learning curves, all its methods: `tables/<cell>.png`.\n\n"
        "## Table 1: mean eval return over the learning curve (mean ± std over seeds)\n\n" + table(groups, "mean")
        + "\n\n## Table 2: max eval return (mean ± std over seeds)\n\n" + table(groups, "max")
        + "\n\n(† stopped by a command's deadline before its last evaluation, so over a shorter curve; – not run yet.)\n\n"
        "## Where LfND ranks\n\n" + lfnd_ranks(groups)
        + "\n\n## Each cell beside the paper's (its 5 seeds, 500 iterations of unstated size, MuJoCo)\n\n" + beside_the_paper(groups)
        + "\n\n## Where each result came from\n\n" + sources(groups, files, results_dir) + "\n"
    )


def render(results_dir: Path) -> str:
    """The markdown of `results_dir/tables.md`, from `results_dir/tables.json` and the files it lists."""
    return markdown(*load_cells(results_dir), results_dir)


def tables(results_dir: Path) -> str:
    """Write `results_dir/tables.md` and each cell's figure; return the markdown."""
    groups, files = load_cells(results_dir)
    text = markdown(groups, files, results_dir)
    for cell, group in groups.items():
        plot_group(results_dir / "tables" / f"{cell}.png", cell, group)
    write_atomic(results_dir / "tables.md", text)
    return text


def main(argv: list[str]) -> int:
    if len(argv) > 1:
        print("usage: python -m experiments.tables [RESULTS_DIR]", file=sys.stderr)
        return 2
    try:
        print(tables(Path(argv[0] if argv else "experiments/results")))
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
