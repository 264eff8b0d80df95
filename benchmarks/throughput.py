"""Training throughput at identical settings: our PPO, LfND-PPO, LfND-TRPO, brax's PPO, raw env.step.

    python -m benchmarks.throughput [preset=cpu|gpu] [envs=walker2d:mjx:all,...] [num_envs=...] [out=DIR]

`envs`: `name[:backend[:cases]]`, cases `all` or a `+`-joined subset of ppo, lfnd_ppo,
lfnd_trpo, brax (raw env.step is always measured).

For each env, in one process and on one device: env steps/s of `Trainer.iterations` (compile
excluded: AOT-compiled first; eval excluded: not called) for `method=rl algo=ppo`,
`method=lfnd algo=ppo` and `method=lfnd algo=trpo` (the env's shipped 10-trajectory demo set),
brax 0.14.2's `ppo.train` at the same env, num_envs, batch, minibatches, unroll, epochs,
episode length and network sizes (its `training/walltime`, i.e. eval excluded, over the epochs
after the first; `benchmarks.brax_ppo` restores `jax.device_put_replicated`), and the raw
simulator ceiling: a `lax.scan` of vmapped `training_env.step` (episode limit + auto-reset, the
wrappers our rollout steps through) with uniform random actions, as many steps per call as one
iteration's rollout. Each trainer's SPS is also given as a fraction of that ceiling. The
simulator and our trainers are called in turn, one call each per round (`common.time_in_turn`),
so that a slow spell of a shared machine does not land on one of them only; brax runs after.
"""

from __future__ import annotations

import sys
import traceback
from typing import Any, Callable

from benchmarks import common

PRESETS = {
    "cpu": dict(
        common.TRAINER_SIZES["cpu"],
        envs=["inverted_pendulum:generalized:all", "walker2d:mjx:ppo"],
        iters_per_call=2,
        warmup=1,
        repeats=5,
        brax_steps_per_epoch=1,
        brax_min_s=0.0,
        compile_workers=2,
        budget_s=0.0,
    ),
    "gpu": dict(
        common.TRAINER_SIZES["gpu"],
        envs=["walker2d:mjx:all"],
        iters_per_call=1,
        warmup=1,
        repeats=1,
        brax_steps_per_epoch=1,
        brax_min_s=100.0,
        compile_workers=8,
        budget_s=0.0,
    ),
}

TRAINERS = (("ppo", "rl", "ppo"), ("lfnd_ppo", "lfnd", "ppo"), ("lfnd_trpo", "lfnd", "trpo"))
CASES = tuple(label for label, _, _ in TRAINERS) + ("brax",)


def parse_env(spec: str) -> tuple[str, str, tuple]:
    """`name[:backend[:cases]]` -> (name, backend, cases); backend defaults to mjx, cases to all."""
    name, backend, cases = (spec.split(":") + ["mjx", "all"][len(spec.split(":")) - 1 :])[:3]
    chosen = CASES if cases == "all" else tuple(cases.split("+"))
    bad = [c for c in chosen if c not in CASES]
    if bad or "ppo" not in chosen:
        raise common.UsageError(f"envs entry {spec!r}: cases must be 'all' or a '+'-joined subset of {', '.join(CASES)} including ppo")
    return name, backend, chosen


def env_step_program(env: Any, num_envs: int, length: int, episode_length: int):
    """(reset, run): `run(state, key)` steps the batch `length` times with random actions."""
    import jax

    from lfnd_jax.envs import training_env

    wrapped = training_env(env, episode_length)
    step = jax.vmap(wrapped.step)

    def reset(key: jax.Array):
        return jax.vmap(wrapped.reset)(jax.random.split(key, num_envs))

    def run(state, key: jax.Array):
        def body(s, k):
            return step(s, jax.random.uniform(k, (num_envs, env.action_size), minval=-1.0, maxval=1.0)), None

        state, _ = jax.lax.scan(body, state, jax.random.split(key, length))
        return state

    return reset, run


def trainer_cases(s: dict, env_name: str, backend: str, labels: tuple, env: Any = None, demos: Any = None) -> list[dict]:
    """Build our trainers named in `labels` for one env; each case holds its trainer and env."""
    cases = []
    for label, method, algo in TRAINERS:
        if label not in labels:
            continue
        trainer, env, demos = common.build_trainer(
            common.trainer_overrides(dict(s, env=env_name, backend=backend), method, algo, s["num_envs"], s["iters_per_call"]),
            env,
            demos if method != "rl" else None,
        )
        cases.append(dict(label=label, method=method, algo=algo, trainer=trainer, env=env))
    return cases


def trainer_result(case: dict, program: common.Program, times: list[float]) -> dict:
    """One trainer's row: its `iterations` program's call times as SPS."""
    trainer = case["trainer"]
    steps = trainer.schedule.env_steps_per_iter * trainer.schedule.iters_per_eval
    return dict(
        label=case["label"],
        method=case["method"],
        algo=case["algo"],
        compile_s=program.compile_s,
        call_s=times,
        env_steps_per_call=steps,
        sps=steps / common.median(times),
        schedule=trainer.schedule.__dict__,
    )


def brax_case(s: dict, trainer: Any) -> dict:
    """brax's PPO at our trainer's settings: 3 evals (2 training epochs, the second steady)."""
    from benchmarks import brax_ppo

    cfg = trainer.config
    sched = trainer.schedule
    per_step = sched.batch_size * sched.num_minibatches * sched.unroll_length
    args = dict(
        env=cfg.env.name,
        backend=cfg.env.backend,
        num_envs=sched.num_envs,
        batch_size=sched.batch_size,
        num_minibatches=sched.num_minibatches,
        unroll_length=sched.unroll_length,
        num_updates_per_batch=cfg.env.num_updates_per_batch,
        episode_length=sched.episode_length,
        discounting=cfg.env.discounting,
        learning_rate=cfg.env.learning_rate,
        entropy_cost=cfg.env.entropy_cost,
        reward_scaling=cfg.env.reward_scaling,
        num_eval_envs=sched.num_eval_envs,
        num_evals=3,
        num_timesteps=2 * s["brax_steps_per_epoch"] * per_step,
        policy_hidden_layer_sizes=tuple(sched.policy_hidden_sizes),
        value_hidden_layer_sizes=tuple(sched.value_hidden_sizes),
        compat="matched",
        max_devices_per_host=1,
    )
    bcfg = dict(brax_ppo.DEFAULTS, **args)
    r = brax_ppo.run(bcfg)
    sps, source = r.get("brax_training_sps_steady"), "training/walltime over the steady epochs"
    if sps is None and r.get("brax_training_sps_per_epoch"):
        sps, source = r["brax_training_sps_per_epoch"][-1], "training/sps of the last epoch"
    keep = ("jax_compat", "schedule", "steady_note", "brax_training_sps_per_epoch", "intervals", "compile_total", "train_wall_s")
    return dict(label="brax_ppo", sps=sps, sps_source=source, settings=args, **{k: r.get(k) for k in keep})


def plan(s: dict) -> tuple[list[common.Program], Callable[[common.Deadline], dict]]:
    """The programs to compile (our trainers and env.step for every env in `s['envs']`) and the
    measurement to run once they are compiled. A failing brax case is recorded, then raised."""
    envs = []
    for spec in s["envs"]:
        env_name, backend, labels = parse_env(spec)
        cases = trainer_cases(s, env_name, backend, labels)
        sched = cases[0]["trainer"].schedule
        rollout_len = sched.num_unrolls * sched.unroll_length * sched.iters_per_eval
        reset, step_run = env_step_program(cases[0]["env"], s["num_envs"], rollout_len, sched.episode_length)
        stepper, reset = common.env_step_programs(f"{env_name}/env_step", reset, step_run)
        for c in cases:
            c["program"], c["start"] = common.trainer_programs(f"{env_name}/{c['label']}", c["trainer"])
        envs.append(dict(name=env_name, backend=backend, labels=labels, cases=cases, reset=reset, stepper=stepper, steps=s["num_envs"] * rollout_len))

    def measure(deadline: common.Deadline) -> dict:
        result = dict(benchmark="throughput", settings=s, meta=common.metadata(), envs={})
        errors = []
        for e in envs:
            res = result["envs"].setdefault(e["name"], dict(backend=e["backend"], trainers=[], skipped=[]))
            cases = e["cases"]
            if deadline.passed():
                res["skipped"] += [f"{c['label']}: time budget spent" for c in cases]
                cases = []
            runs = [common.timed_run(e["stepper"], e["reset"])] + [common.timed_run(c["program"], c["start"]) for c in cases]
            states, times = common.time_in_turn(runs, s["warmup"], s["repeats"], deadline)
            del runs, states
            res["env_step"] = dict(compile_s=e["stepper"].compile_s, call_s=times[0], env_steps_per_call=e["steps"], sps=e["steps"] / common.median(times[0]))
            print(f"[throughput] {e['name']} raw env.step: {res['env_step']['sps']:,.0f} SPS", file=sys.stderr, flush=True)
            for case, case_times in zip(cases, times[1:]):
                res["trainers"].append(trainer_result(case, case["program"], case_times))
                print(f"[throughput] {e['name']} {case['label']}: {res['trainers'][-1]['sps']:,.0f} SPS", file=sys.stderr, flush=True)
            if "brax" in e["labels"] and deadline.left() > s["brax_min_s"]:
                ratios(res)
                common.save_progress(s, "throughput", result, f"{e['name']}: brax's PPO was still running")
                try:
                    res["brax_ppo"] = brax_case(s, e["cases"][0]["trainer"])
                    print(f"[throughput] {e['name']} brax_ppo: {common.fmt(res['brax_ppo'].get('sps'))} SPS", file=sys.stderr, flush=True)
                except Exception as err:  # recorded, then the benchmark fails
                    res["brax_ppo"] = dict(error=f"{type(err).__name__}: {err}", traceback=traceback.format_exc())
                    errors.append(err)
            elif "brax" in e["labels"]:
                res["skipped"].append(f"brax_ppo: less than brax_min_s={s['brax_min_s']} s of the time budget left")
            ratios(res)
        if errors:
            raise RuntimeError(f"throughput: {len(errors)} case(s) failed: {errors[0]}") from errors[0]
        return result

    programs = [p for e in envs for p in [e["stepper"], e["reset"]] + [p for c in e["cases"] for p in (c["program"], c["start"])]]
    return programs, measure


def run(s: dict) -> dict:
    """`plan`, compile, measure."""
    return common.run_plan(plan, s)


def ratios(res: dict) -> None:
    """The issue's ratios for one env, where both sides were measured."""
    by = {t["label"]: t["sps"] for t in res["trainers"]}
    ceiling = res["env_step"]["sps"]
    for t in res["trainers"]:
        t["fraction_of_env_step"] = t["sps"] / ceiling
    brax = (res.get("brax_ppo") or {}).get("sps")
    res["ratios"] = {
        "ppo_over_brax_ppo": by["ppo"] / brax if brax and "ppo" in by else None,
        "lfnd_ppo_over_ppo": by["lfnd_ppo"] / by["ppo"] if {"ppo", "lfnd_ppo"} <= by.keys() else None,
        "lfnd_trpo_over_ppo": by["lfnd_trpo"] / by["ppo"] if {"ppo", "lfnd_trpo"} <= by.keys() else None,
    }


def markdown(r: dict) -> str:
    s = r["settings"]
    lines = [
        f"### Throughput (training env steps/s, compile and eval excluded; preset={s['preset']})",
        common.machine_line(r["meta"]),
        f"{s['num_envs']} envs, batch {s['batch_size']} x {s['num_minibatches']} minibatches, unroll {s['unroll_length']}, "
        f"epochs, learning rate, discount, reward scaling: each env's yaml (both sides), policy {s['policy_hidden_sizes']}, value {s['value_hidden_sizes']}, "
        f"episode {s['episode_length']}; median of {s['repeats']} calls after {s['warmup']} warm-up.",
        "",
    ]
    rows = []
    for env, res in r["envs"].items():
        ceiling = res.get("env_step", {}).get("sps")
        for t in res["trainers"]:
            rows.append([f"{env} ({res['backend']})", t["label"], common.fmt(t["sps"]), common.fmt(t["fraction_of_env_step"], ".2f"), common.fmt(t["compile_s"], ".1f")])
        b = res.get("brax_ppo")
        if b:
            rows.append([f"{env} ({res['backend']})", "brax_ppo 0.14.2", common.fmt(b.get("sps")) if "error" not in b else "error", common.fmt(b["sps"] / ceiling, ".2f") if b.get("sps") and ceiling else "—", "—"])
        if ceiling:
            rows.append([f"{env} ({res['backend']})", "raw env.step (random actions)", common.fmt(ceiling), "1.00", common.fmt(res["env_step"]["compile_s"], ".1f")])
        for skip in res["skipped"]:
            rows.append([f"{env} ({res['backend']})", f"skipped ({skip})", "—", "—", "—"])
    lines.append(common.table(["env", "trainer", "SPS", "fraction of env.step", "compile s (parallel)"], rows))
    for env, res in r["envs"].items():
        q = res.get("ratios") or {}
        lines.append(
            f"\n{env}: PPO / brax PPO = {common.fmt(q.get('ppo_over_brax_ppo'), '.2f')}, "
            f"LfND-PPO / PPO = {common.fmt(q.get('lfnd_ppo_over_ppo'), '.2f')}, LfND-TRPO / PPO = {common.fmt(q.get('lfnd_trpo_over_ppo'), '.2f')}"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(common.main(sys.modules[__name__], "throughput"))
