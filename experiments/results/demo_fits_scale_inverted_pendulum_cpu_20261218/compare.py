"""The tables of this directory's README: for each (algo, noise ratio) directory and variant, the
eval-return curve's mean, its max and its final value (each mean ± std over the seeds) with
`method.demo_fits_scale` true (`true/`) and false (`false/`), and, for TRPO's LfND and LfND-noW,
both again with `algo.kl_on_demos=false` (`kl_on_demos_false/{true,false}/`).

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
    print("| algo | noise ratio | method | kl_on_demos | demo_fits_scale | curve mean | max | final |")
    print("|---|---|---|---|---|---|---|---|")
    for case in sorted(p for p in HERE.iterdir() if p.is_dir() and (p / "false").is_dir()):
        algo, ratio = case.name.split("_nr")
        kl_settings = {"true": case, "false": case / "kl_on_demos_false"} if algo == "trpo" else {"-": case}
        for variant in ("lfnd", "lfnd_now", "il", "lba"):
            for kl, runs in kl_settings.items():
                for setting in ("true", "false"):
                    path = runs / setting / f"{variant}.json"
                    if path.exists():
                        print(f"| {algo} | {ratio} | {variant} | {kl} | {setting} | {row(path)} |")


if __name__ == "__main__":
    main()
