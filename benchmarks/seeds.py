"""Seeds in one program: `jax.vmap` over `trainer.init` / `trainer.iterations` vs sequential runs.

    python -m benchmarks.seeds [preset=cpu|gpu] [seeds=1,5,16] [num_envs=...] [out=DIR]

For each S in `seeds`: one compiled `jit(vmap(iterations))` call trains S seeds (each with its
own `num_envs` envs); sequentially, the single-seed compiled `iterations` is called once per
seed, S times, each on its own seed's state. Reported: wall time of both, total SPS of both and
speedup = sequential / vmapped. Compile excluded (all programs compile first).
"""

from __future__ import annotations

import sys
import time
from typing import Callable

from benchmarks import common

PRESETS = {
    "cpu": dict(
        common.TRAINER_PRESETS["cpu"],
        method="rl",
        algo="ppo",
        seeds=[4],
        warmup=1,
        repeats=2,
        compile_workers=2,
        budget_s=0.0,
    ),
    "gpu": dict(
        common.TRAINER_PRESETS["gpu"],
        method="rl",
        algo="ppo",
        num_envs=512,
        batch_size=256,
        num_minibatches=8,
        seeds=[1, 5, 16],
        warmup=1,
        repeats=1,
        compile_workers=8,
        budget_s=0.0,
    ),
}


def plan(s: dict) -> tuple[list[common.Program], Callable[[common.Deadline], dict]]:
    """The single-seed program and one vmapped program per seed count, and the measurement."""
    import jax

    trainer, _, _ = common.build_trainer(common.trainer_overrides(s, s["method"], s["algo"], s["num_envs"], 1))
    demos = trainer.demos  # the shipped set's instances for a demo method, else None; shared by every seed
    init_many = jax.vmap(trainer.init, in_axes=(0, None))
    single, init = common.trainer_programs("seeds/single", trainer)
    vmapped, starts, seed_keys = {}, {}, {}
    for n in s["seeds"]:
        keys = jax.random.split(jax.random.key(0), n)
        args = (jax.eval_shape(init_many, keys, demos), demos)
        vmapped[n] = common.Program(f"seeds/vmap{n}", jax.vmap(trainer.iterations, in_axes=(0, None)), args)
        starts[n] = common.start_program(f"seeds/vmap{n}/init", init_many, keys, demos)
        seed_keys[n] = list(keys)  # each sequential run's key, cut out here: slicing in `measure` would compile

    def measure(deadline: common.Deadline) -> dict:
        result = dict(benchmark="seeds", settings=s, meta=common.metadata(), cases=[], skipped=[])
        steps = trainer.schedule.env_steps_per_iter
        for n in s["seeds"]:
            if deadline.passed():
                result["skipped"].append(f"{n} seeds: time budget spent")
                continue
            states = starts[n].compiled(*starts[n].args)
            states, vtimes = common.time_calls(vmapped[n].compiled, states, (demos,), s["warmup"], s["repeats"])
            del states
            singles = [init.compiled(k, demos) for k in seed_keys[n]]
            singles[0], _ = common.time_calls(single.compiled, singles[0], (demos,), s["warmup"], 0)
            seq = []
            for _ in range(s["repeats"]):
                t = time.perf_counter()
                for i in range(n):
                    singles[i], m = single.compiled(singles[i], demos)
                    jax.block_until_ready((singles[i], m))
                seq.append(time.perf_counter() - t)
            del singles
            v, q = common.median(vtimes), common.median(seq)
            result["cases"].append(dict(seeds=n, vmapped_call_s=vtimes, sequential_s=seq, vmapped_sps=n * steps / v, sequential_sps=n * steps / q,
                                        speedup=q / v, compile_s=vmapped[n].compile_s))
            print(f"[seeds] {n}: vmapped {n * steps / v:,.0f} SPS, sequential {n * steps / q:,.0f} SPS, speedup {q / v:.2f}", file=sys.stderr, flush=True)
        return result

    return [single, init, *vmapped.values(), *starts.values()], measure


def run(s: dict) -> dict:
    """`plan`, compile, measure."""
    return common.run_plan(plan, s)


def markdown(r: dict) -> str:
    s = r["settings"]
    lines = [
        f"### Seeds vmapped in one program vs sequential ({s['env']}, {s['backend']}, method={s['method']} algo={s['algo']}, "
        f"{s['num_envs']} envs per seed; preset={s['preset']})",
        common.machine_line(r["meta"]),
        "",
        common.table(
            ["seeds", "vmapped s/iter", "sequential s/iter", "vmapped SPS (all seeds)", "sequential SPS", "speedup"],
            [[c["seeds"], common.fmt(common.median(c["vmapped_call_s"]), ".3f"), common.fmt(common.median(c["sequential_s"]), ".3f"),
              common.fmt(c["vmapped_sps"]), common.fmt(c["sequential_sps"]), common.fmt(c["speedup"], ".2f")] for c in r["cases"]],
        ),
    ]
    lines += [f"\nskipped: {x}" for x in r["skipped"]]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(common.main(sys.modules[__name__], "seeds"))
