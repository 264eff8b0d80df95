"""The table of this directory's README: for each (algo, noise ratio) directory and variant, the
eval-return curve's mean, its max and its final value (each mean ± std over the seeds) with
`method.demo_fits_scale` true (`true/`) and false (`false/`).

    PYTHONPATH=. python experiments/results/demo_fits_scale_inverted_pendulum_cpu_20261218/compare.py
"""

from __future__ import annotations

import json
from pathlib import Path

from experiments.report import statistics

HERE = Path(__file__).parent


def row(path: Path) -> str:
    per_seed = statistics(json.loads(path.read_text()))
    return " | ".join(f"{per_seed[s].mean():.1f} ± {per_seed[s].std():.1f}" for s in ("mean", "max", "final"))


def main() -> None:
    print("| algo | noise ratio | method | demo_fits_scale | curve mean | max | final |")
    print("|---|---|---|---|---|---|---|")
    for case in sorted(p for p in HERE.iterdir() if p.is_dir() and (p / "false").is_dir()):
        algo, ratio = case.name.split("_nr")
        for variant in ("lfnd", "lfnd_now", "il", "lba"):
            for setting in ("true", "false"):
                path = case / setting / f"{variant}.json"
                print(f"| {algo} | {ratio} | {variant} | {setting} | {row(path)} |")


if __name__ == "__main__":
    main()
