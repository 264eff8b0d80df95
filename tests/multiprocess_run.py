"""Run twice by tests/test_parallel.py, as process 0 and 1 of a `distributed=true` run on one
machine (JAX_COORDINATOR_ADDRESS, JAX_NUM_PROCESSES=2, JAX_PROCESS_ID set; one CPU device each):
parallel_run.py's short run over both processes' devices. Prints JSON.

`multiprocess_run.py RUN_DIR plain`: the run, no checkpoints; `... RUN_DIR cut`: the run with a
checkpoint after each of its 2 evals, stopped after the first; `... RUN_DIR resume`: that run
resumed from its checkpoint."""

import json
import sys
from pathlib import Path

import jax
import numpy as np
from parallel_run import PENDULUM, SHORT

from lfnd_jax import compose_config
from lfnd_jax.config import load_run_config
from lfnd_jax.host_loop import run


class Interrupt(Exception):
    pass


def stop_after_first_eval(e, state, evaluation):
    raise Interrupt


def main(run_dir: Path, mode: str) -> None:
    lines = []
    if mode == "resume":
        state, summary = run(load_run_config(run_dir), run_dir, log=lines.append, resume=True)
    else:
        overrides = PENDULUM + SHORT + ["distributed=true"] + (["checkpoint_every=1"] if mode == "cut" else [])
        try:
            state, summary = run(compose_config(overrides), run_dir, log=lines.append, on_eval=stop_after_first_eval if mode == "cut" else None)
        except Interrupt:
            print(json.dumps({"process": jax.process_index(), "interrupted": True}))
            return
    obs = state.env_state.obs
    print(json.dumps({
        "process": jax.process_index(),
        "processes": jax.process_count(),
        "local_devices": jax.local_device_count(),
        "summary_num_devices": summary["num_devices"],
        "obs_devices": len(obs.sharding.device_set),
        "obs_local_shard_shapes": sorted({tuple(s.data.shape) for s in obs.addressable_shards}),
        "rows": {k: [r[k] for r in summary["rows"]] for k in ("loss_total", "loss_policy", "loss_value", "approx_kl", "train_episode_return")},
        "eval_returns": [e["eval_return"] for e in summary["evals"]],
        "final_obs": np.concatenate([np.asarray(s.data) for s in sorted(obs.addressable_shards, key=lambda s: s.index[0].start or 0)]).tolist(),
        "log_lines": lines,
        "files": sorted(p.name for p in run_dir.iterdir()) if run_dir.is_dir() else [],
    }))


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2])
    sys.exit(0)
