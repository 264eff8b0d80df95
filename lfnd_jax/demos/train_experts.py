"""`python -m lfnd_jax.demos.train_experts env=walker2d size=gpu [trainer overrides] [out=DIR] [time_budget_s=S]`.

Trains an expert with our PPO (`method=rl` unless overridden) and keeps a policy snapshot after
every one of the schedule's `num_evals` chunks. Training itself does not stop to evaluate: once
it is done, all snapshots are evaluated together, `vmap`-ed in one program (`num_eval_envs`
deterministic episodes each), because an episode of 1000 sequential steps costs the same wall
time for one policy as for forty. The expert is the snapshot with the best eval return; the
immature policy is the one whose eval return is closest to a third of the way from the untrained
policy's (evaluated with them) to the expert's (the paper's "immature agent"). Where an untrained
policy scores about 0, as in all the paper's envs but humanoidstandup, that is a third of the
expert's; an untrained humanoidstandup policy scores ~10,000, about a third of an expert's.
Both are written as policy files to DIR (default `lfnd_jax/data/policies/<env>/`), their eval
returns in the files' meta; DIR/run gets the resolved config, `summary.json` (schedule, timings,
the untrained policy's and every snapshot's returns) and `learning_curve.png`.

`time_budget_s` caps the training wall time (compile excluded): no chunk after the first
starts once it is spent, and the snapshots taken so far are evaluated and written as usual, so
a run that must fit a command's time limit still yields its policies (`summary.json` says
where it stopped).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np
from omegaconf import OmegaConf

from lfnd_jax import compile_cache
from lfnd_jax import config as config_lib
from lfnd_jax.demos import POLICY_DIR, DemoError
from lfnd_jax.envs import make_env
from lfnd_jax.files import write_atomic
from lfnd_jax.policy_io import save_policy
from lfnd_jax.host_loop import mean_train_return, plot_curve, policy_meta, run_identity, train_return_text
from lfnd_jax.trainer import make_trainer


def pick_immature(returns: list[float], expert_index: int, floor: float = 0.0, fraction: float = 1 / 3) -> int:
    """Index of the snapshot whose return is closest to `fraction` of the way from `floor` (the
    untrained policy's return) to the expert's."""
    target = floor + fraction * (returns[expert_index] - floor)
    candidates = [i for i in range(len(returns)) if i != expert_index] or [expert_index]
    return min(candidates, key=lambda i: abs(returns[i] - target))


def train_experts(overrides: list[str], out_dir: Optional[Path] = None, log=print, time_budget_s: Optional[float] = None) -> dict:
    """Train (for at most `time_budget_s` s of training), evaluate every snapshot, write
    expert.msgpack and immature.msgpack; return their paths."""
    if not any(o.startswith("method=") for o in overrides):
        overrides = ["method=rl"] + overrides
    cfg, size_note = config_lib.resolve_size(config_lib.compose_checked(overrides))
    sched = config_lib.schedule(cfg)
    out_dir = Path(out_dir or POLICY_DIR / cfg.env.name)
    run_dir = out_dir / "run"
    run_dir.mkdir(parents=True, exist_ok=True)
    write_atomic(run_dir / "config.yaml", OmegaConf.to_yaml(OmegaConf.structured(cfg)))
    env = make_env(cfg.env.name, cfg.env.backend)
    trainer = make_trainer(cfg, env)
    identity = run_identity(cfg, env)  # fixes the git revision now, before the training
    log(
        f"train_experts: env={cfg.env.name} ({cfg.env.backend}) | {size_note} | device {identity['device']} | "
        f"{sched.num_envs} envs, {sched.env_steps_per_iter:,} steps/iter, {sched.num_iterations} iterations, "
        f"{sched.num_evals} snapshots"
    )

    t0 = time.time()
    state = jax.jit(trainer.init)(jax.random.key(cfg.seed))
    untrained = jax.device_get((state.params, state.normalizer))
    iterations = jax.jit(trainer.iterations, donate_argnums=0).lower(state).compile()
    log(f"compiled in {time.time() - t0:.1f} s")
    snapshots, chunks, train_time = [], [], 0.0
    steps_per_chunk = sched.iters_per_eval * sched.env_steps_per_iter
    for c in range(sched.num_evals):
        if c > 0 and time_budget_s is not None and train_time >= time_budget_s:
            log(f"time budget of {time_budget_s:.0f} s spent after {c} of {sched.num_evals} chunks; evaluating those snapshots")
            break
        t = time.time()
        state, m_iter = iterations(state)
        m_iter = jax.device_get(m_iter)
        dt = time.time() - t
        train_time += dt
        snapshots.append(jax.device_get((state.params, state.normalizer)))
        chunks.append(dict(env_steps=(c + 1) * steps_per_chunk, sps=steps_per_chunk / dt, train_return=mean_train_return(m_iter)))
        log(
            f"[snapshot {c + 1}/{sched.num_evals}] steps {chunks[-1]['env_steps']:,} | {chunks[-1]['sps']:,.0f} SPS | "
            + train_return_text(m_iter)
        )

    t = time.time()
    stacked = jax.tree.map(lambda *xs: np.stack(xs), untrained, *snapshots)
    keys = jnp.broadcast_to(jax.random.key(cfg.seed + 1), (len(snapshots) + 1,))
    evals = jax.device_get(jax.jit(trainer.evaluate_snapshots)(*stacked, keys))
    eval_time = time.time() - t
    untrained_eval, *snapshot_evals = ({k: float(v[i]) for k, v in evals.items()} for i in range(len(chunks) + 1))
    for chunk, snapshot_eval in zip(chunks, snapshot_evals):
        chunk.update(snapshot_eval)
    returns = [chunk["eval_return"] for chunk in chunks]
    log(
        f"evaluated {len(chunks)} snapshots and the untrained policy × {sched.num_eval_envs} episodes in {eval_time:.1f} s: "
        + ", ".join(f"{r:.0f}" for r in returns)
        + f" (untrained {untrained_eval['eval_return']:.0f})"
    )

    summary = dict(
        **identity,
        schedule=dataclasses.asdict(sched),
        train_seconds=train_time,
        train_sps=len(chunks) * steps_per_chunk / train_time,
        time_budget_s=time_budget_s,
        stopped_early=len(chunks) < sched.num_evals,
        eval_seconds=eval_time,
        untrained=untrained_eval,
        snapshots=chunks,
    )
    write_atomic(run_dir / "summary.json", json.dumps(summary, indent=1))
    plot_curve(
        run_dir / "learning_curve.png",
        np.array([c["env_steps"] for c in chunks]),
        np.array(returns),
        np.array([c["eval_return_std"] for c in chunks]),
        f"{cfg.env.name} · expert training ({cfg.algo.name}) · seed {cfg.seed}",
        None,
    )
    expert = max(range(len(returns)), key=returns.__getitem__)
    written = {}
    for role, index in (("expert", expert), ("immature", pick_immature(returns, expert, untrained_eval["eval_return"]))):
        params, normalizer = snapshots[index]
        chunk = chunks[index]
        meta = policy_meta(
            summary, role=role, env_steps=chunk["env_steps"], eval_return=chunk["eval_return"], eval_return_std=chunk["eval_return_std"]
        )
        written[role] = save_policy(out_dir / f"{role}.msgpack", params.policy, normalizer, meta)
        log(f"{role}: snapshot at {chunk['env_steps']:,} steps, eval return {chunk['eval_return']:.1f} ± {chunk['eval_return_std']:.1f} -> {written[role]}")
    return written


def main(argv: Optional[list] = None) -> int:
    compile_cache.use_default()
    args = list(sys.argv[1:] if argv is None else argv)
    own = {key: a.split("=", 1)[1] for a in args for key in ("out", "time_budget_s") if a.startswith(f"{key}=")}
    overrides = [a for a in args if a.split("=", 1)[0] not in ("out", "time_budget_s")]
    try:
        try:
            budget = float(own["time_budget_s"]) if "time_budget_s" in own else None
        except ValueError:
            raise config_lib.ConfigError(f"time_budget_s must be a number of seconds, got '{own['time_budget_s']}'") from None
        train_experts(overrides, Path(own["out"]) if "out" in own else None, time_budget_s=budget)
    except (config_lib.ConfigError, DemoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
