"""Scaling: training SPS of our PPO vs num_envs, and LfND-PPO's overhead vs demo instances.

    python -m benchmarks.scaling [preset=cpu|gpu] [num_envs_list=2048,8192] [demo_instances=1000,100000] [out=DIR]

num_envs sweep: `method=rl algo=ppo` at each num_envs (sequences per iteration = max(batch_size
x num_minibatches, num_envs), so a large batch of envs unrolls once), next to the raw
`env.step` ceiling at the same num_envs (`with_env_step`). Demo sweep: `method=lfnd algo=ppo`
at `num_envs` with the env's shipped set cut or tiled (trajectories repeated in order, the last
one cut) to exactly M instances (the trainer pads them to N x T slots, `demo_slots`), next to
`method=rl` at the same size; overhead = 1 - SPS_lfnd / SPS_rl. All programs compile first,
`compile_workers` at a time. Each PPO case and its env.step ceiling are timed in turn
(`common.time_in_turn`), and so are the LfND cases with the PPO case they are measured against.
"""

from __future__ import annotations

import sys
from typing import Any, Callable

import numpy as np

from benchmarks import common
from benchmarks.throughput import env_step_program

PRESETS = {
    "cpu": dict(
        common.TRAINER_PRESETS["cpu"],
        num_envs_list=[16, 64],
        demo_instances=[20000],
        with_env_step=True,
        warmup=1,
        repeats=5,
        compile_workers=2,
        budget_s=0.0,
    ),
    "gpu": dict(
        common.TRAINER_PRESETS["gpu"],
        num_envs_list=[2048, 8192, 32768, 65536],
        demo_instances=[1000, 100000],
        with_env_step=True,
        warmup=1,
        repeats=1,
        compile_workers=8,
        budget_s=0.0,
    ),
}


def tiled_demos(demos: Any, instances: int) -> Any:
    """A set of exactly `instances` valid steps: `demos`' trajectories in order, repeated as
    needed, the last one cut short."""
    from lfnd_jax import Demonstrations

    idx, lengths, total, i = [], [], 0, 0
    while total < instances:
        j = i % demos.num_trajectories
        take = min(int(demos.lengths[j]), instances - total)
        idx.append(j)
        lengths.append(take)
        total += take
        i += 1
    idx = np.asarray(idx)
    noisy = None if demos.noisy is None else demos.noisy[idx]
    return Demonstrations.from_arrays(
        demos.observations[idx], demos.actions[idx], demos.rewards[idx], lengths=lengths, noisy=noisy, meta=dict(demos.meta, tiled_to=instances)
    )


def _case(s: dict, label: str, method: str, num_envs: int, env: Any, demos: Any = None) -> dict:
    trainer, env, _ = common.build_trainer(common.trainer_overrides(s, method, "ppo", num_envs, 1), env, demos)
    return dict(label=label, method=method, num_envs=num_envs, trainer=trainer, env=env)


def plan(s: dict) -> tuple[list[common.Program], Callable[[common.Deadline], dict]]:
    """Every case's program (and env.step's at each PPO num_envs), and the measurement."""
    from lfnd_jax import load_demos, make_env

    env = make_env(s["env"], s["backend"])
    shipped = load_demos(s["env"])
    cases = [_case(s, f"ppo@{n}", "rl", n, env) for n in s["num_envs_list"]]
    if s["num_envs"] not in s["num_envs_list"]:
        cases.append(_case(s, f"ppo@{s['num_envs']}", "rl", s["num_envs"], env))
    for m in s["demo_instances"]:
        cases.append(_case(s, f"lfnd_ppo@{s['num_envs']},M={m}", "lfnd", s["num_envs"], env, tiled_demos(shipped, m)))
        cases[-1]["demo_instances"] = m
        cases[-1]["demo_slots"] = int(cases[-1]["trainer"].demos.valid.shape[0])
    for c in cases:
        c["program"], c["start"] = common.trainer_programs(f"scaling/{c['label']}", c["trainer"])
        if s["with_env_step"] and c["method"] == "rl":
            sched = c["trainer"].schedule
            length = sched.num_unrolls * sched.unroll_length
            reset, step_run = env_step_program(env, c["num_envs"], length, sched.episode_length)
            program, start = common.env_step_programs(f"scaling/env_step@{c['num_envs']}", reset, step_run)
            c["stepper"] = (start, c["num_envs"] * length, program)

    # PPO at `num_envs` and the LfND cases measured against it are timed in turn, as one group.
    groups: dict = {}
    for c in cases:
        groups.setdefault(c["num_envs"] if c["num_envs"] == s["num_envs"] else c["label"], []).append(c)

    def measure(deadline: common.Deadline) -> dict:
        result = dict(benchmark="scaling", settings=s, meta=common.metadata(), cases=[], skipped=[])
        for group in groups.values():
            if deadline.passed():
                result["skipped"] += [f"{c['label']}: time budget spent" for c in group]
                continue
            runs = []
            for c in group:
                runs.append(common.timed_run(c["program"], c["start"]))
                if "stepper" in c:
                    start, _, program = c["stepper"]
                    runs.append(common.timed_run(program, start))
            states, times = common.time_in_turn(runs, s["warmup"], s["repeats"], deadline)
            del runs, states
            times = iter(times)
            for c in group:
                trainer, call_s = c["trainer"], next(times)
                steps = trainer.schedule.env_steps_per_iter
                row = dict(label=c["label"], method=c["method"], num_envs=c["num_envs"], demo_instances=c.get("demo_instances"), demo_slots=c.get("demo_slots"),
                           batch_size=trainer.schedule.batch_size, num_unrolls=trainer.schedule.num_unrolls,
                           env_steps_per_iter=steps, call_s=call_s, sps=steps / common.median(call_s), compile_s=c["program"].compile_s)
                if "stepper" in c:
                    row["env_step_sps"] = c["stepper"][1] / common.median(next(times))
                    row["fraction_of_env_step"] = row["sps"] / row["env_step_sps"]
                result["cases"].append(row)
                ceiling = f" (raw env.step {row['env_step_sps']:,.0f})" if "env_step_sps" in row else ""
                print(f"[scaling] {c['label']}: {row['sps']:,.0f} SPS{ceiling}", file=sys.stderr, flush=True)
            common.save_progress(s, "scaling", result, f"the cases after {group[-1]['label']}")
        base = next((r["sps"] for r in result["cases"] if r["method"] == "rl" and r["num_envs"] == s["num_envs"]), None)
        for r in result["cases"]:
            if r["method"] == "lfnd" and base:
                r["overhead_vs_ppo"] = 1.0 - r["sps"] / base
        return result

    programs = [p for c in cases for p in [c["program"], c["start"]] + ([c["stepper"][0], c["stepper"][2]] if "stepper" in c else [])]
    return programs, measure


def run(s: dict) -> dict:
    """`plan`, compile, measure."""
    return common.run_plan(plan, s)


def markdown(r: dict) -> str:
    s = r["settings"]
    ppo = [c for c in r["cases"] if c["method"] == "rl"]
    lfnd = [c for c in r["cases"] if c["method"] == "lfnd"]
    lines = [
        f"### Scaling ({s['env']}, {s['backend']}; preset={s['preset']})",
        common.machine_line(r["meta"]),
        "",
        common.table(
            ["num_envs", "batch x minibatches", "unrolls", "PPO SPS", "env.step SPS", "fraction"],
            [[c["num_envs"], f"{c['batch_size']} x {s['num_minibatches']}", c["num_unrolls"], common.fmt(c["sps"]),
              common.fmt(c.get("env_step_sps")), common.fmt(c.get("fraction_of_env_step"), ".2f")] for c in ppo],
        ),
        "",
        f"LfND-PPO at {s['num_envs']} envs vs demo instances (shipped set cut/tiled):",
        "",
        common.table(
            ["demo instances", "slots (N x T)", "LfND-PPO SPS", "overhead vs PPO"],
            [[c["demo_instances"], c.get("demo_slots", "—"), common.fmt(c["sps"]), common.fmt(100 * c["overhead_vs_ppo"], ".1f") + " %" if "overhead_vs_ppo" in c else "—"] for c in lfnd],
        ),
    ]
    lines += [f"\nskipped: {x}" for x in r["skipped"]]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(common.main(sys.modules[__name__], "scaling"))
