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
   group is the study's figure.
Writes `DIR/<env>_<algo>/noise_identification.{json,md,png}`. Seeds are 0..n-1. The demo set is
the trainer's `demos=` (after `--`; a path or a shipped set's name), else the env's shipped set.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from experiments.sweep import git_revision, parse_options, resolved, run_cli, train_sets, train_seeds
from lfnd_jax import config as config_lib
from lfnd_jax import weighting
from lfnd_jax.demos import DemoError, Demonstrations, instances, load_demos
from lfnd_jax.envs import make_env


@dataclass
class NoiseIdConfig:
    env: str = "walker2d"
    algo: str = "trpo"
    seeds: int = 5
    groups: int = 10
    out: str = "experiments/results/noise_identification"


def instance_groups(demos: Demonstrations, mean_weights: np.ndarray, groups: int, max_length: int) -> list[Demonstrations]:
    """The instances sorted by mean weight (lowest first), cut into `groups` equal sets; each set
    is packed into the same number of pseudo-trajectories of at most `max_length` instances,
    padded to one length, so that all sets share one shape (IL uses (s, a) only)."""
    valid = np.arange(demos.rewards.shape[1])[None, :] < demos.lengths[:, None]
    obs, actions, rewards = demos.observations[valid], demos.actions[valid], demos.rewards[valid]
    noisy = np.repeat(demos.noisy, demos.lengths) if demos.noisy is not None else np.zeros(len(obs), bool)
    splits = np.array_split(np.argsort(mean_weights, kind="stable"), groups)
    num_pieces = -(-max(len(idx) for idx in splits) // max_length)
    length = max(-(-len(idx) // num_pieces) for idx in splits)
    out = []
    for idx in splits:
        pieces = np.array_split(idx, num_pieces)
        pad = lambda x: np.stack([np.concatenate([x[p], np.zeros((length - len(p),) + x.shape[1:], x.dtype)]) for p in pieces])
        group = Demonstrations.from_arrays(
            pad(obs), pad(actions), pad(rewards), lengths=[len(p) for p in pieces],
            meta=dict(mean_weight=float(mean_weights[idx].mean()), noisy_fraction=float(noisy[idx].mean()), size=len(idx)),
        )
        out.append(group)
    return out


def noise_identification(cfg: NoiseIdConfig, trainer_overrides: list[str], log=print) -> dict:
    base = [f"env={cfg.env}", f"algo={cfg.algo}", *trainer_overrides]
    lfnd_cfg, sched = resolved(base + ["method=lfnd"])
    il_cfg, _ = resolved(base + ["method=il"])
    if cfg.groups < 2:
        raise config_lib.ConfigError(f"groups must be >= 2, got {cfg.groups}")
    env = make_env(cfg.env, lfnd_cfg.env.backend)
    demos = load_demos(lfnd_cfg.demos or cfg.env, env.observation_size, env.action_size, sched.episode_length)
    if demos.noisy is None:
        raise DemoError(f"the {cfg.env} set has no `noisy` flags: nothing to identify")

    state, lfnd_metrics = train_seeds(lfnd_cfg, env, demos, cfg.seeds)
    inst = instances(demos, lfnd_cfg.env.discounting)  # the trainer's layout: valid instances first, then padding
    valid = np.asarray(inst.valid)
    per_seed = (np.asarray(state.demo_weight_sum) / np.asarray(state.iteration)[:, None])[:, valid]  # [S, M]
    traj_index = np.asarray(inst.traj_index)[valid]
    auroc = [
        float(weighting.auroc(weighting.trajectory_means(jnp.asarray(w), traj_index, demos.num_trajectories), ~demos.noisy))
        for w in per_seed
    ]
    log(f"LfND ({lfnd_cfg.method.weighting}): AUROC of per-trajectory mean weights per seed: " + ", ".join(f"{a:.2f}" for a in auroc))

    rows = []
    groups = instance_groups(demos, per_seed.mean(axis=0), cfg.groups, sched.episode_length)
    _, il_metrics = train_sets(il_cfg, env, groups, cfg.seeds)
    for g, group in enumerate(groups):
        curves = np.asarray(il_metrics["eval"]["eval_return"][g])  # [S, E]
        rows.append(dict(group=g + 1, **group.meta, il_mean=curves.mean(axis=1).tolist(), il_max=curves.max(axis=1).tolist(), il_final=curves[:, -1].tolist()))
        log(f"group {g + 1}/{cfg.groups}: mean weight {group.meta['mean_weight']:.3f}, noisy {group.meta['noisy_fraction']:.2f}, IL final {curves[:, -1].mean():.1f}")
    returns = demos.returns()
    return dict(
        env=cfg.env, algo=cfg.algo, seeds=list(range(cfg.seeds)), overrides=base, weighting=lfnd_cfg.method.weighting,
        auroc=auroc, lfnd_final_return=np.asarray(lfnd_metrics["eval"]["eval_return"])[:, -1].tolist(), groups=rows,
        env_steps=sched.num_iterations * sched.env_steps_per_iter, device=jax.devices()[0].device_kind, git=git_revision(),
        demo_return_clean=float(returns[~demos.noisy].mean()), demo_return_noisy=float(returns[demos.noisy].mean()),
    )


def write(result: dict, out_dir: Path) -> str:
    """JSON, a markdown table and the figure (IL mean / max / final return per weight group)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "noise_identification.json").write_text(json.dumps(result))
    stat = lambda row, k: (np.mean(row[k]), np.std(row[k]))
    lines = [
        f"# Noise identification: {result['env']}, {result['algo']}, {len(result['seeds'])} seeds, {result['env_steps']:,} env steps "
        f"(device {result['device']}, git {result['git']})\n",
        f"AUROC of per-trajectory mean weights (clean vs noisy), per seed: {', '.join(f'{a:.2f}' for a in result['auroc'])}\n",
        "| group (low → high weight) | mean weight | noisy fraction | IL mean | IL max | IL final |",
        "|---|---|---|---|---|---|",
    ]
    for row in result["groups"]:
        cells = [f"{m:.1f} ± {s:.1f}" for m, s in (stat(row, k) for k in ("il_mean", "il_max", "il_final"))]
        lines.append(f"| {row['group']} | {row['mean_weight']:.3f} | {row['noisy_fraction']:.2f} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    (out_dir / "noise_identification.md").write_text(text)
    fig, ax = plt.subplots(figsize=(6, 4))
    groups = [r["group"] for r in result["groups"]]
    for k in ("il_mean", "il_max", "il_final"):
        ax.plot(groups, [np.mean(r[k]) for r in result["groups"]], marker="o", label=k.replace("il_", "IL "))
    ax.axhline(result["demo_return_clean"], color="g", ls="--", lw=1, label="clean demos")
    ax.axhline(result["demo_return_noisy"], color="r", ls=":", lw=1, label="noisy demos")
    ax.set_xlabel("instance group, by LfND's mean weight (low → high)")
    ax.set_ylabel("eval return")
    ax.set_title(f"{result['env']} · {result['algo']}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "noise_identification.png", dpi=100)
    plt.close(fig)
    return text


def main(argv: Optional[list] = None) -> int:
    def body() -> None:
        cfg, trainer_overrides = parse_options(list(sys.argv[1:] if argv is None else argv), NoiseIdConfig())
        print(write(noise_identification(cfg, trainer_overrides), Path(cfg.out) / f"{cfg.env}_{cfg.algo}"))

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
