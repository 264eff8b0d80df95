"""`python -m experiments.stage out=DIR cells=walker2d:trpo,halfcheetah:trpo [folders=1]`.

Fills a noise-ratio study folder, `DIR/noise_ratio/`, from the committed results, so that a
device command's `experiments/table_cells.sh ... DIR noise_ratio/...` trains only what is
missing and its comparison reads every method's runs: for each ENV:ALGO of `cells`, every ratio
group (`<env>_<algo>_nr<r>/`) of every committed `results/noise_ratio_<env>_<algo>_*/` folder,
in name order (its results, set records and the sets present: those committed and those made
elsewhere and carried), and the table cell's `rl.json` (from the folders `results/tables.json` lists
for that cell; the base RL run does not depend on the demos) in each group that lacks one. A file
already in DIR is kept (so a rerun on a warm machine keeps what its programs wrote); one that
differs from a committed file of the same name is told, and so is a set record staged without
its set (a method trained there would regenerate it, and on a GPU not bit for bit).

`folders=1` copies nothing: it prints what staging reads under `experiments/results/` (the
folders and `tables.json`), one per line, for leaving the rest out of a device command's tree
(its 64 MiB limit).
"""

from __future__ import annotations

import filecmp
import json
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from experiments.options import parse_own_options, run_cli
from experiments.tables import MANIFEST
from lfnd_jax import config as config_lib

RESULTS = Path(__file__).resolve().parent / "results"
STAGED = ("*.json", "demos_*.npz")  # a group's results, set records and sets (not .partial, .lock, figures)


@dataclass
class StageConfig:
    out: Optional[str] = None
    cells: Optional[str] = None  # comma list of ENV:ALGO
    folders: int = 0  # 1: print the folders staging reads, copy nothing


def parsed_cells(cells: Optional[str]) -> list[tuple[str, str]]:
    """(env, algo) of each `ENV:ALGO` in the comma list, or a `ConfigError` naming the bad one."""
    if not cells:
        raise config_lib.ConfigError("cells=ENV:ALGO[,ENV:ALGO...] is required, e.g. cells=walker2d:trpo")
    pairs = []
    for cell in cells.split(","):
        env, sep, algo = cell.partition(":")
        if not sep or not env or algo not in config_lib.ALGO_NAMES:
            raise config_lib.ConfigError(f"cells: '{cell}' is not ENV:ALGO with ALGO {' or '.join(config_lib.ALGO_NAMES)}")
        pairs.append((env, algo))
    return pairs


def study_folders(results: Path, env: str, algo: str) -> list[Path]:
    """The committed noise-ratio folders of (env, algo), in name order."""
    return sorted(d for d in results.glob(f"noise_ratio_{env}_{algo}_*") if d.is_dir())


def table_rl(results: Path, env: str, algo: str) -> Path:
    """The table cell's `rl.json`, from the folders `results/tables.json` lists for the cell."""
    manifest = results / MANIFEST
    folders = json.loads(manifest.read_text()).get(f"{env}_{algo}", [])
    for folder in folders:
        if (results / folder / "rl.json").is_file():
            return results / folder / "rl.json"
    raise config_lib.ConfigError(f"{manifest}: no folder of cell {env}_{algo} holds rl.json")


def read_folders(results: Path, pairs: list[tuple[str, str]]) -> list[Path]:
    """Every results folder that staging `pairs` reads, and `tables.json`, each once."""
    folders = []
    for env, algo in pairs:
        folders += study_folders(results, env, algo) + [table_rl(results, env, algo).parent.parent]
    return list(dict.fromkeys(folders + [results / MANIFEST]))


def copy_new(source: Path, target: Path, log=print) -> None:
    """`source` to `target` unless `target` exists; told if the two differ."""
    if not target.exists():
        shutil.copy2(source, target)
    elif not filecmp.cmp(source, target, shallow=False):
        log(f"kept {target} (differs from {source})")


def stage(out: Path, pairs: list[tuple[str, str]], results: Path = RESULTS, log=print) -> list[Path]:
    """Fill `out/noise_ratio/` for `pairs` (the module's docstring); the staged group folders."""
    staged = []
    for env, algo in pairs:
        targets = []
        for folder in study_folders(results, env, algo):
            for group in sorted(g for g in folder.glob(f"{env}_{algo}_nr*") if g.is_dir()):
                target = out / "noise_ratio" / group.name
                target.mkdir(parents=True, exist_ok=True)
                for pattern in STAGED:
                    for source in sorted(group.glob(pattern)):
                        copy_new(source, target / source.name, log)
                targets.append(target)
        rl = table_rl(results, env, algo)
        for target in dict.fromkeys(targets):
            if not (target / "rl.json").exists():  # a group's own base-RL run, if it has one, stays
                shutil.copy2(rl, target / "rl.json")
        staged += targets
    staged = sorted(set(staged))
    for target in staged:
        log(f"{target}: {', '.join(sorted(p.name for p in target.iterdir()))}")
        for record in sorted(target.glob("demos_*.json")):
            if not record.with_suffix(".npz").exists():
                log(f"warning: {target.name}: {record.name} without its set: a method trained there regenerates it, "
                    "and a set regenerated on a GPU can differ from the record (‡ in the comparison); carry the set")
    return staged


def main(argv: Optional[list] = None) -> int:
    def body() -> None:
        cfg = parse_own_options(list(sys.argv[1:] if argv is None else argv), StageConfig(), "experiments.stage")
        pairs = parsed_cells(cfg.cells)
        if cfg.folders:
            print("\n".join(str(f.relative_to(RESULTS)) for f in read_folders(RESULTS, pairs)))
            return
        if not cfg.out:
            raise config_lib.ConfigError("out=DIR is required (the table_cells.sh OUT whose noise_ratio/ to fill)")
        stage(Path(cfg.out), pairs)

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
