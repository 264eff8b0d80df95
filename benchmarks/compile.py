"""Time to the first finished training iteration in a fresh process, cold and warm cache.

    python -m benchmarks.compile [preset=cpu|gpu] [env=walker2d] [programs=stored,traced] [out=DIR]

For each of `programs`, starts a child process (`child=true`) twice with the same new, empty
`JAX_COMPILATION_CACHE_DIR` (min compile time 0): `cold` fills it, `warm` reads it. The child
does what `lfnd_jax.host_loop.run` does before its first progress line, timing each phase from its
own start (before `import jax`): import, build env + trainer, `lfnd_jax.host_loop.compile_loop`
(what `run` calls: `init` run while `iterations` and `evaluate` compile concurrently; it returns
once `iterations` has compiled, `evaluate` compiling on beside the training), then the first
`iterations` call (one iteration). `stored`: with the CLI's stored programs
(`lfnd_jax.program_cache`: `cold` exports them, `warm` reads them instead of tracing);
`traced`: without them, as `host_loop.run` called from Python (every start traces).
`time_to_first_iteration_s` is that call's end; `process_wall_s` is the parent's clock around
the whole child, interpreter start-up and the end of `evaluate`'s compile (the child waits for
it before it exits) included. Runs children before this process touches a
device, so on a GPU the child gets the whole memory.
"""

from __future__ import annotations

import time

_T0 = time.perf_counter()

import json  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402

from benchmarks import common  # noqa: E402

_SIZES = ("env", "backend", "method", "algo", "programs", "episode_length", "unroll_length", "num_envs", "batch_size", "num_minibatches",
          "num_eval_envs", "policy_hidden_sizes", "value_hidden_sizes")
PRESETS = {
    "cpu": dict(
        common.TRAINER_PRESETS["cpu"],
        method="rl",
        algo="ppo",
        programs=["stored", "traced"],
        child=False,
        timeout_s=600,
    ),
    "gpu": dict(
        common.TRAINER_PRESETS["gpu"],
        method="rl",
        algo="ppo",
        programs=["stored", "traced"],
        child=False,
        timeout_s=300,
    ),
}


def child(s: dict) -> dict:
    """The phases of a fresh process up to its first finished iteration, seconds since start."""
    import jax

    from lfnd_jax import program_cache
    from lfnd_jax.host_loop import compile_loop

    marks = {"import_s": time.perf_counter() - _T0}
    trainer, _, _ = common.build_trainer(common.trainer_overrides(s, s["method"], s["algo"], s["num_envs"], 1))
    marks["build_s"] = time.perf_counter() - _T0
    programs = program_cache.for_config(trainer.config) if s["programs"] == ["stored"] else None
    state, iterations, _ = compile_loop(trainer, jax.random.key(0), None, programs=programs)
    jax.block_until_ready(state)
    marks["compiled_s"] = time.perf_counter() - _T0
    state, metrics = iterations(state)
    jax.block_until_ready((state, metrics))
    marks["time_to_first_iteration_s"] = time.perf_counter() - _T0
    return dict(marks=marks, device_kind=jax.devices()[0].device_kind)


def _child_args(s: dict) -> list[str]:
    def text(v):
        return ",".join(map(str, v)) if isinstance(v, list) else str(v)

    return [f"preset={s['preset']}", "child=true", *(f"{k}={text(s[k])}" for k in _SIZES)]


def run(s: dict) -> dict:
    """For each of `programs`: a cold then a warm child; each phase's timestamps and the parent's
    wall clock. After each child the runs so far are written (`common.save_progress`), so a
    command cut off by its time limit keeps each finished child's phases."""
    unknown = sorted(set(s["programs"]) - {"stored", "traced"})
    if unknown:
        raise common.UsageError(f"programs: unknown {', '.join(unknown)} (known: stored, traced)")
    result = dict(benchmark="compile", settings=s, meta=common.metadata(), runs={})
    for programs in s["programs"]:
        with tempfile.TemporaryDirectory(prefix="lfnd_compile_bench_") as cache:
            env = dict(os.environ, JAX_COMPILATION_CACHE_DIR=cache, JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
                       PYTHONPATH=os.pathsep.join(p for p in (str(common.ROOT), os.environ.get("PYTHONPATH", "")) if p))
            for mode in ("cold", "warm"):
                name = f"{programs} {mode}"
                t = time.perf_counter()
                proc = subprocess.run([sys.executable, "-m", "benchmarks.compile", *_child_args(dict(s, programs=[programs]))],
                                      env=env, cwd=common.ROOT, capture_output=True, text=True, timeout=s["timeout_s"])
                wall = time.perf_counter() - t
                if proc.returncode:
                    raise RuntimeError(f"compile benchmark child ({name}) exited {proc.returncode}:\n{proc.stderr[-3000:]}")
                out = json.loads(proc.stdout.strip().splitlines()[-1])
                result["runs"][name] = dict(out, process_wall_s=wall, cache_files=sum(len(f) for _, _, f in os.walk(cache)))
                print(f"[compile] {name}: first iteration after {out['marks']['time_to_first_iteration_s']:.1f} s "
                      f"(process {wall:.1f} s)", file=sys.stderr, flush=True)
                common.save_progress(s, "compile", result, f"the children after {name}")
    return result


def markdown(r: dict) -> str:
    s = r["settings"]
    keys = ("import_s", "build_s", "compiled_s", "time_to_first_iteration_s")
    rows = [[mode, *(common.fmt(x["marks"][k], ".1f") for k in keys), common.fmt(x["process_wall_s"], ".1f")] for mode, x in r["runs"].items()]
    return "\n".join([
        f"### Time to first iteration, fresh process ({s['env']}, {s['backend']}, {s['num_envs']} envs, method={s['method']}; preset={s['preset']})",
        common.machine_line(r["meta"]),
        "Seconds since the child's start (before `import jax`); cold = empty persistent cache, warm = the same cache, new process; "
        "stored = with the CLI's stored programs (`lfnd_jax.program_cache`), traced = without.",
        "",
        common.table(["programs, cache", "imported", "built", "init run, iterations + evaluate compiled", "first iteration done", "process wall"], rows),
    ])


if __name__ == "__main__":
    argv = sys.argv[1:]
    settings = common.parse_settings(argv, PRESETS, "compile")
    if settings["child"]:
        print(json.dumps(child(settings)), flush=True)
        sys.exit(0)
    sys.exit(common.main(sys.modules[__name__], "compile", argv))
