"""The noise-identification study's training (`python -m experiments.noise_identification`):
LfND's per-instance demo weights, their AUROC against the `noisy` flags, and IL on the instances
grouped by weight.

Imports jax, flax and brax, which take seconds: the CLI imports this module only after its
options are checked.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from experiments.options import Variant
from experiments.programs import demo_facts, train_sets, train_seeds
from lfnd_jax import config as config_lib
from lfnd_jax import weighting
from lfnd_jax.demos import DemoError, Demonstrations, instances, load_demos
from lfnd_jax.envs import make_env
from lfnd_jax.files import write_atomic
from lfnd_jax.provenance import git_revision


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


def trajectory_groups(demos: Demonstrations, mean_weights: np.ndarray, traj_index: np.ndarray, groups: int) -> list[Demonstrations]:
    """The trajectories sorted by their instances' mean weight (lowest first), cut into `groups`
    equal sets of whole trajectories (`groups` must divide their number; every set has one
    shape). Unlike `instance_groups`, each set keeps whole episodes, so the groups differ by
    demonstrator, not by time step: a per-instance sort puts the clean episodes' last steps (whose
    return-to-go is cut off by the episode's end) low and their middles high."""
    per_traj = np.asarray(weighting.trajectory_means(jnp.asarray(mean_weights), jnp.asarray(traj_index), demos.num_trajectories))
    noisy = demos.noisy if demos.noisy is not None else np.zeros(demos.num_trajectories, bool)
    out = []
    for idx in np.array_split(np.argsort(per_traj, kind="stable"), groups):
        in_group = np.isin(traj_index, idx)
        group = Demonstrations.from_arrays(
            demos.observations[idx], demos.actions[idx], demos.rewards[idx], lengths=demos.lengths[idx], noisy=noisy[idx],
            meta=dict(
                mean_weight=float(mean_weights[in_group].mean()), noisy_fraction=float(np.repeat(noisy[idx], demos.lengths[idx]).mean()),
                size=int(demos.lengths[idx].sum()), trajectories=idx.tolist(),
            ),
        )
        out.append(group)
    return out


def lfnd_weights(runs: dict[str, Variant], env, demos: Demonstrations, valid: np.ndarray, seeds: int, path: Optional[Path], log=print) -> dict:
    """Step 1: each valid demo instance's weight (`valid`: the trainer's instance mask) averaged
    over every iteration of `seeds` LfND runs (`per_seed`, [S, M] in the trainer's instance
    order), LfND's final eval returns, the env steps, and the device and git revision it trained
    on. Kept in `path` (an .npz, written whole or not at all) and read back from it on a rerun
    with the same overrides and seeds, so a study that a command's time limit ends during its IL
    step does not train LfND again; `ConfigError` if `path` holds another run's weights."""
    overrides, lfnd_cfg, sched = runs["lfnd"]
    if path is not None and path.exists():
        with np.load(path) as f:
            meta, per_seed, final = json.loads(str(f["meta"])), f["per_seed"], f["lfnd_final_return"]
        if (meta.get("overrides"), meta.get("seeds")) != (list(overrides), seeds):
            raise config_lib.ConfigError(
                f"{path}: LfND weights of another run (overrides {meta.get('overrides')}, seeds {meta.get('seeds')}; "
                f"this one: {list(overrides)}, seeds {seeds}); delete it or choose another out="
            )
        log(f"LfND's weights read from {path} (trained before), not trained again")
        return dict(meta, per_seed=per_seed, lfnd_final_return=final)
    state, metrics = train_seeds(lfnd_cfg, env, demos, seeds, "LfND", log)
    meta = dict(
        overrides=list(overrides), seeds=seeds, env_steps=sched.num_iterations * sched.env_steps_per_iter,
        device=jax.devices()[0].device_kind, git=git_revision(),
    )
    per_seed = (np.asarray(state.demo_weight_sum) / np.asarray(state.iteration)[:, None])[:, valid]
    final = np.asarray(metrics["eval"]["eval_return"])[:, -1]
    if path is not None:
        data = io.BytesIO()
        np.savez(data, meta=json.dumps(meta), per_seed=per_seed, lfnd_final_return=final)
        write_atomic(path, data.getvalue())
        log(f"LfND's weights written to {path}")
    return dict(meta, per_seed=per_seed, lfnd_final_return=final)


def noise_identification(
    runs: dict[str, Variant], seeds: int, groups: int, log=print, weights_path: Optional[Path] = None, group_by: str = "instance"
) -> dict:
    """The study's steps 1-3, `seeds` seeds of `runs["lfnd"]` and of `runs["il"]` on each of
    `groups` weight groups (the CLI's checked configs) of instances (`instance_groups`, the
    paper's) or, `group_by="trajectory"`, of whole trajectories (`trajectory_groups`): the
    result the CLI writes. Step 1's weights are kept in `weights_path` (`lfnd_weights`)."""
    _, lfnd_cfg, sched = runs["lfnd"]
    il_cfg = runs["il"].train_cfg
    env_name = lfnd_cfg.env.name
    env = make_env(env_name, lfnd_cfg.env.backend)
    source = lfnd_cfg.demos or env_name  # a path, or the env's shipped set
    demos = load_demos(source, env.observation_size, env.action_size, sched.episode_length)
    if demos.noisy is None or demos.noisy.all() or not demos.noisy.any():
        what = "no `noisy` flags" if demos.noisy is None else f"{int(demos.noisy.sum())} noisy of its {demos.num_trajectories} trajectories"
        raise DemoError(f"the demo set {source!r} has {what}: the study needs clean and noisy trajectories to tell apart")
    if group_by == "trajectory" and demos.num_trajectories % groups:
        raise config_lib.ConfigError(
            f"group_by=trajectory: groups={groups} must divide the set's {demos.num_trajectories} trajectories "
            f"(e.g. {', '.join(str(d) for d in range(2, demos.num_trajectories + 1) if demos.num_trajectories % d == 0)})"
        )

    inst = instances(demos, lfnd_cfg.env.discounting)  # the trainer's layout: valid instances first, then padding
    valid = np.asarray(inst.valid)
    lfnd = lfnd_weights(runs, env, demos, valid, seeds, weights_path, log)
    per_seed = lfnd["per_seed"]  # [S, M]
    traj_index = np.asarray(inst.traj_index)[valid]
    auroc = [
        float(weighting.auroc(weighting.trajectory_means(jnp.asarray(w), traj_index, demos.num_trajectories), ~demos.noisy))
        for w in per_seed
    ]
    log(f"LfND ({lfnd_cfg.method.weighting}): AUROC of per-trajectory mean weights per seed: " + ", ".join(f"{a:.2f}" for a in auroc))

    rows = []
    if group_by == "trajectory":
        weight_groups = trajectory_groups(demos, per_seed.mean(axis=0), traj_index, groups)
    else:
        weight_groups = instance_groups(demos, per_seed.mean(axis=0), groups, sched.episode_length)
    _, il_metrics = train_sets(il_cfg, env, weight_groups, seeds, f"IL on {groups} weight groups" + (" of whole trajectories" if group_by == "trajectory" else ""), log)
    for g, group in enumerate(weight_groups):
        curves = np.asarray(il_metrics["eval"]["eval_return"][g])  # [S, E]
        rows.append(dict(group=g + 1, **group.meta, il_mean=curves.mean(axis=1).tolist(), il_max=curves.max(axis=1).tolist(), il_final=curves[:, -1].tolist()))
        log(f"group {g + 1}/{groups}: mean weight {group.meta['mean_weight']:.3f}, noisy {group.meta['noisy_fraction']:.2f}, IL final {curves[:, -1].mean():.1f}")
    return dict(
        env=env_name, algo=lfnd_cfg.algo.name, seeds=list(range(seeds)), overrides=lfnd["overrides"], weighting=lfnd_cfg.method.weighting, group_by=group_by,
        auroc=auroc, lfnd_final_return=np.asarray(lfnd["lfnd_final_return"]).tolist(), groups=rows,
        env_steps=lfnd["env_steps"], device=jax.devices()[0].device_kind, git=git_revision(), lfnd_device=lfnd["device"], lfnd_git=lfnd["git"],
        **demo_facts(demos),
    )
