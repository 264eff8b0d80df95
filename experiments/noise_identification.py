"""`python -m experiments.noise_identification env=walker2d algo=trpo seeds=5 out=DIR [-- TRAINER_OVERRIDES]`.

The paper's noise-identification study (Section 4.3): does LfND's weighting tell good demo
instances from bad ones?
1. LfND (`method=lfnd`, the config's weighting) trains `seeds` seeds in one program; each demo
   instance's weight is averaged over every iteration (`TrainState.demo_weight_sum`), then over
   seeds.
2. The AUROC of each trajectory's mean weight against the set's `noisy` flags (clean = positive),
   per seed.
3. The instances, sorted by mean weight, are cut into `groups` equal groups; IL (`method=il`,
   same trainer settings) trains on each group alone, `seeds` seeds each, all groups and seeds in
   one program (the groups are packed to one shape); its mean / max / final eval return per
   group is the study's figure. `group_by=trajectory` (beyond the paper) cuts whole
   trajectories, sorted by their mean weight, into the groups instead (`groups` must divide
   their number): a per-instance sort also sorts by time step (an episode's last steps have a
   cut-off return-to-go), so its groups are not demo sets of one kind.
Writes `DIR/<env>_<algo>/noise_identification.{json,md,png}` (`noise_identification_by_trajectory.*`
for trajectory groups), and step 1's weights to
`lfnd_weights.npz` there as soon as LfND is trained: a rerun with the same options reads them
instead of training LfND again, so the study fits two device commands where it does not fit one
(another run's weights in that file are an error naming it). Seeds are 0..n-1. The demo set is
the trainer's `demos=` (after `--`; a path or a shipped set's name), else the env's shipped set;
it must have both clean and noisy trajectories (else one error line naming it, before LfND trains).
The trainer's overrides go to both runs, but for LfND's own `method.*` keys (its weighting,
`method.delta`, `method.bootstrap_truncated`, ...), which go to LfND alone.
Every option, the trainer's too, is checked before the training (`experiments.weight_groups`)
and jax are imported, so a typo costs half a second.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from experiments.options import Variant, override_key, parse_options, resolved_variants, run_cli
from lfnd_jax import config as config_lib
from lfnd_jax.files import save_figure, write_atomic


@dataclass
class NoiseIdConfig:
    env: str = "walker2d"
    algo: str = "trpo"
    seeds: int = 5
    groups: int = 10
    group_by: str = "instance"  # or "trajectory": groups of whole trajectories (beyond the paper; weight_groups.trajectory_groups)
    out: str = "experiments/results/noise_identification"


GROUP_BY = ("instance", "trajectory")


def output_stem(group_by: str) -> str:
    """The result files' name: the paper's instance groups, or `_by_trajectory`, so both can sit
    beside one `lfnd_weights.npz` (the second run trains IL only)."""
    return "noise_identification" + ("_by_trajectory" if group_by == "trajectory" else "")


def lfnd_only(override: str) -> bool:
    """Whether a trainer override sets a `method.*` key that LfND reads and IL does not (the
    weighting's: `method.weighting`, `method.delta`, `method.bootstrap_truncated`, ...)."""
    key = override_key(override)
    name = key.removeprefix("method.")
    return key.startswith("method.") and name in config_lib.METHOD_KEYS["lfnd"] and name not in config_lib.METHOD_KEYS["il"]


def checked_runs(cfg: NoiseIdConfig, trainer_overrides: list[str]) -> dict[str, Variant]:
    """The LfND and IL runs' resolved configs, LfND's `method.*` settings (`lfnd_only`) given to
    LfND alone; `ConfigError` for the first bad option, the trainer's overrides included, before
    anything is built."""
    if cfg.groups < 2:
        raise config_lib.ConfigError(f"groups must be >= 2, got {cfg.groups}")
    if cfg.group_by not in GROUP_BY:
        raise config_lib.ConfigError(f"group_by must be one of {', '.join(GROUP_BY)}, got '{cfg.group_by}'")
    lfnd = resolved_variants(cfg.env, cfg.algo, trainer_overrides, {"lfnd": ["method=lfnd"]})
    il = resolved_variants(cfg.env, cfg.algo, [o for o in trainer_overrides if not lfnd_only(o)], {"il": ["method=il"]})
    return {**lfnd, **il}


def write(result: dict, out_dir: Path) -> str:
    """JSON, a markdown table and the figure (IL mean / max / final return per weight group)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    stem = output_stem(result["group_by"])
    write_atomic(out_dir / f"{stem}.json", json.dumps(result))
    stat = lambda row, k: (np.mean(row[k]), np.std(row[k]))
    lines = [
        f"# Noise identification: {result['env']}, {result['algo']}, {len(result['seeds'])} seeds, {result['env_steps']:,} env steps "
        f"(device {result['device']}, git {result['git']}"
        + ("" if (result["lfnd_device"], result["lfnd_git"]) == (result["device"], result["git"]) else
           f"; LfND's weights from an earlier command: device {result['lfnd_device']}, git {result['lfnd_git']}")
        + ")\n",
        f"AUROC of per-trajectory mean weights (clean vs noisy), per seed: {', '.join(f'{a:.2f}' for a in result['auroc'])}\n",
        *(["IL's groups are of whole trajectories (`group_by=trajectory`), not the paper's instance groups.\n"] if result["group_by"] == "trajectory" else []),
        "| group (low → high weight) | mean weight | noisy fraction | IL mean | IL max | IL final |",
        "|---|---|---|---|---|---|",
    ]
    for row in result["groups"]:
        cells = [f"{m:.1f} ± {s:.1f}" for m, s in (stat(row, k) for k in ("il_mean", "il_max", "il_final"))]
        lines.append(f"| {row['group']} | {row['mean_weight']:.3f} | {row['noisy_fraction']:.2f} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    write_atomic(out_dir / f"{stem}.md", text)
    fig, ax = plt.subplots(figsize=(6, 4))
    groups = [r["group"] for r in result["groups"]]
    for k in ("il_mean", "il_max", "il_final"):
        ax.plot(groups, [np.mean(r[k]) for r in result["groups"]], marker="o", label=k.replace("il_", "IL "))
    ax.axhline(result["demo_return_clean"], color="g", ls="--", lw=1, label="clean demos")
    ax.axhline(result["demo_return_noisy"], color="r", ls=":", lw=1, label="noisy demos")
    ax.set_xlabel(f"{result['group_by']} group, by LfND's mean weight (low → high)")
    ax.set_ylabel("eval return")
    ax.set_title(f"{result['env']} · {result['algo']}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out_dir / f"{stem}.png")
    plt.close(fig)
    return text


def main(argv: Optional[list] = None) -> int:
    def body() -> None:
        cfg, trainer_overrides = parse_options(list(sys.argv[1:] if argv is None else argv), NoiseIdConfig())
        runs = checked_runs(cfg, trainer_overrides)
        from experiments.weight_groups import noise_identification  # jax's import takes seconds: only once every option is checked

        out_dir = Path(cfg.out) / f"{cfg.env}_{cfg.algo}"
        result = noise_identification(runs, cfg.seeds, cfg.groups, weights_path=out_dir / "lfnd_weights.npz", group_by=cfg.group_by)
        print(write(result, out_dir))

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
