"""Run by tests/test_parallel.py in a subprocess with XLA_FLAGS=--xla_force_host_platform_device_count=2
(the flag must be set before jax is imported): the same short run on 1 and on 2 devices; prints JSON."""

import json
import sys

import jax
import numpy as np
from overrides import SHIPPED_DEMOS
from overrides import PENDULUM as CARTPOLE

from lfnd_jax import ConfigError, compose_config
from lfnd_jax.host_loop import run

PENDULUM = CARTPOLE + [SHIPPED_DEMOS]  # the default method, lfnd, needs a set: the cartpole ships none
SHORT = ["num_timesteps=1280", "size.num_evals=2", "checkpoint_every=0"]  # 4 iterations of 320 steps


def main() -> None:
    out = {"device_count": jax.local_device_count(), "runs": {}, "errors": {}}
    compiled = []  # names of the jitted functions XLA compiled (a persistent-cache hit compiles nothing)
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, _, **kw: compiled.append(kw.get("fun_name")) if event == "/jax/core/compile/backend_compile_duration" else None
    )
    for n in (1, 2):
        compiled.clear()
        state, summary = run(compose_config(PENDULUM + SHORT + [f"num_devices={n}"]), log=lambda *_: None)
        obs = state.env_state.obs
        out["runs"][n] = {
            "summary_num_devices": summary["num_devices"],
            "obs_devices": len(obs.sharding.device_set),
            "obs_shard_shapes": sorted({tuple(s.data.shape) for s in obs.addressable_shards}),
            "obs_shape": list(obs.shape),
            "params_replicated": bool(jax.tree.leaves(state.params)[0].sharding.is_fully_replicated),
            "rows": {k: [r[k] for r in summary["rows"]] for k in ("loss_total", "loss_policy", "loss_value", "approx_kl", "train_episode_return")},
            "final_obs": np.asarray(obs).tolist(),
            "compiles": {name: compiled.count(name) for name in ("jit(init)", "jit(iterations)", "jit(evaluate)")},
        }
    bad = {"not_dividing": ["size.num_envs=9", "size.batch_size=9", "num_devices=2"], "too_many": ["num_devices=4"]}
    for name, overrides in bad.items():
        try:
            run(compose_config(PENDULUM + SHORT + overrides), log=lambda *_: None)
            out["errors"][name] = None
        except ConfigError as err:
            out["errors"][name] = str(err)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
    sys.exit(0)
