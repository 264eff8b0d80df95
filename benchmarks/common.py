"""Shared pieces of the benchmarks: key=value settings with presets, run metadata, building a
trainer at given sizes, compiling several programs at once, timing compiled calls, output.

Every benchmark module has `PRESETS = {"cpu": {...}, "gpu": {...}}`, `run(settings) -> dict`
and `markdown(result) -> str`; `main(module, argv)` parses `preset=NAME key=value ...`, runs
it and writes `out/<name>.json` and `out/<name>.md`. jax is imported lazily so that
`benchmarks.compile` can time a fresh process from before the import.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import sys
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

from lfnd_jax.files import write_atomic
from lfnd_jax.provenance import git_revision

ROOT = Path(__file__).resolve().parents[1]


class UsageError(ValueError):
    """A bad command-line setting; `main` prints it and exits with code 2."""


# The trainer sizes every benchmark starts from: the CI-sized CPU run and brax's walker2d
# settings on one GPU; TRAINER_PRESETS adds the env. Each benchmark's PRESETS adds its own keys
# (and may override these).
TRAINER_SIZES = {
    "cpu": dict(
        episode_length=1000,
        unroll_length=20,
        num_envs=16,
        batch_size=16,
        num_minibatches=4,
        num_eval_envs=4,
        policy_hidden_sizes=[32, 32],
        value_hidden_sizes=[64, 64],
    ),
    "gpu": dict(
        episode_length=1000,
        unroll_length=20,
        num_envs=2048,
        batch_size=1024,
        num_minibatches=32,
        num_eval_envs=128,
        policy_hidden_sizes=[32, 32, 32, 32],
        value_hidden_sizes=[256, 256, 256, 256, 256],
    ),
}
TRAINER_PRESETS = {
    "cpu": dict(env="inverted_pendulum", backend="generalized", **TRAINER_SIZES["cpu"]),
    "gpu": dict(env="walker2d", backend="mjx", **TRAINER_SIZES["gpu"]),
}


def _convert(key: str, text: str, default: Any) -> Any:
    """`text` as the type of `default`: bool, int (accepts 3e6), float, list (comma-separated), str."""
    try:
        if isinstance(default, bool):
            if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError(text)
            return text.lower() in ("true", "1", "yes")
        if isinstance(default, int):
            value = float(text)
            if value != int(value):
                raise ValueError(text)
            return int(value)
        if isinstance(default, float):
            return float(text)
        if isinstance(default, (list, tuple)):
            parts = [p for p in text.strip("[]()").split(",") if p.strip()]
            kind = type(default[0]) if default else str
            return [_convert(key, p.strip(), kind()) for p in parts]
    except ValueError:
        raise UsageError(f"{key}={text!r}: expected {type(default).__name__}") from None
    return text


def parse_settings(argv: Sequence[str], presets: dict, name: str) -> dict:
    """`preset=cpu|gpu` (default cpu) then `key=value` overrides of that preset's keys."""
    args = dict(a.split("=", 1) for a in argv if "=" in a)
    bad = [a for a in argv if "=" not in a]
    if bad:
        raise UsageError(f"bad argument(s) {' '.join(bad)}: expected key=value")
    preset = args.pop("preset", "cpu")
    if preset not in presets:
        raise UsageError(f"preset={preset!r}: one of {', '.join(presets)}")
    settings = dict(presets[preset], preset=preset, out=args.pop("out", f"benchmarks/out/{name}"))
    for key, text in args.items():
        if key not in settings:
            raise UsageError(f"unknown key {key!r} for benchmarks.{name}; valid: {', '.join(sorted(settings))}")
        settings[key] = _convert(key, text, settings[key])
    return settings


def metadata() -> dict:
    """Device, library versions, machine and git revision: what a number was measured on."""
    from importlib import metadata as md

    import jax

    versions = {"python": platform.python_version()}
    for dist in ("jax", "jaxlib", "brax", "mujoco", "mujoco-mjx", "flax", "optax"):
        try:
            versions[dist] = md.version(dist)
        except md.PackageNotFoundError:
            versions[dist] = None
    versions["jax"] = jax.__version__
    devices = jax.devices()
    return {
        "device_kind": devices[0].device_kind,
        "platform": devices[0].platform,
        "device_count": len(devices),
        "cpu_count": os.cpu_count(),
        "machine": platform.machine(),
        "versions": versions,
        "git_revision": git_revision(),
        "argv": sys.argv[1:],
        "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def trainer_overrides(s: dict, method: str = "rl", algo: str = "ppo", num_envs: Optional[int] = None, iters: int = 1) -> list[str]:
    """Hydra overrides for a benchmark case: the benchmark's env and sizes, `iters` iterations per
    `Trainer.iterations` call (one evaluation chunk), checkpoints off."""
    num_envs = num_envs or s["num_envs"]
    sequences = max(s["batch_size"] * s["num_minibatches"], num_envs)
    batch_size = sequences // s["num_minibatches"]
    steps = sequences * s["unroll_length"]
    return [
        f"env={s['env']}",
        f"env.backend={s['backend']}",
        f"method={method}",
        f"algo={algo}",
        "algo.policy_scale=state",  # brax's parametrisation: the same networks as brax's PPO
        "size=gpu",
        f"size.num_envs={num_envs}",
        f"size.batch_size={batch_size}",
        f"size.num_minibatches={s['num_minibatches']}",
        f"size.unroll_length={s['unroll_length']}",
        f"size.episode_length={s['episode_length']}",
        f"size.num_eval_envs={s['num_eval_envs']}",
        "size.num_evals=1",
        f"size.policy_hidden_sizes=[{','.join(map(str, s['policy_hidden_sizes']))}]",
        f"size.value_hidden_sizes=[{','.join(map(str, s['value_hidden_sizes']))}]",
        f"num_timesteps={steps * iters}",
        "checkpoint_every=0",
    ]


def build_trainer(overrides: list[str], env: Any = None, demos: Any = None):
    """(trainer, env, demos) for Hydra overrides; the env's shipped demo set if the method needs one."""
    from lfnd_jax import compose_config, load_demos, make_env, make_trainer
    from lfnd_jax.config import DEMO_METHODS, to_train_config

    cfg = to_train_config(compose_config(overrides))
    env = env or make_env(cfg.env.name, cfg.env.backend)
    if demos is None and cfg.method.name in DEMO_METHODS:
        demos = load_demos(cfg.env.name)
    return make_trainer(cfg, env, demos), env, demos


@dataclass
class Program:
    """A function to compile for abstract arguments; `compiled` and `compile_s` are filled in."""

    name: str
    fn: Callable
    args: tuple
    donate: tuple = (0,)
    compiled: Any = None
    compile_s: float = float("nan")


def compile_programs(programs: list[Program], workers: int, raise_errors: bool = True) -> list[Optional[BaseException]]:
    """Lower and compile every program, `workers` at a time (XLA compiles in parallel; tracing
    holds the GIL). Programs whose lowered text is identical (the same trainer built twice) are
    compiled once. `compile_s` of each is its own wall time, inflated by the others' and, for a
    duplicate, the time it waited. Returns each program's exception (None if it compiled);
    raises the first if `raise_errors`."""
    import jax

    lock = threading.Lock()
    inflight: dict = {}

    def one(p: Program) -> Optional[BaseException]:
        t = time.perf_counter()
        try:
            lowered = jax.jit(p.fn, donate_argnums=p.donate).lower(*p.args)
            key = hashlib.sha256(lowered.as_text().encode()).hexdigest()
            with lock:
                future, owner = inflight.get(key), key not in inflight
                if owner:
                    future = inflight[key] = Future()
            if owner:
                try:
                    future.set_result(lowered.compile())
                except Exception as err:  # handed to the duplicates too
                    future.set_exception(err)
            p.compiled = future.result()
        except Exception as err:  # returned to the caller, who decides
            return err
        p.compile_s = time.perf_counter() - t
        return None

    with ThreadPoolExecutor(max(1, workers)) as pool:
        errors = list(pool.map(one, programs))
    first = next((e for e in errors if e is not None), None)
    if raise_errors and first is not None:
        raise first
    return errors


def time_calls(compiled: Callable, state: Any, extra: tuple, warmup: int, repeats: int) -> tuple[Any, list[float]]:
    """Call `compiled(state, *extra) -> (state, ...)` warmup + repeats times, chaining the state;
    the wall time of each timed call, synchronised on its whole output."""
    states, times = time_in_turn([(compiled, state, extra)], warmup, repeats)
    return states[0], times[0]


def time_in_turn(runs: list[tuple[Callable, Any, tuple]], warmup: int, repeats: int, deadline: Optional["Deadline"] = None) -> tuple[list, list[list[float]]]:
    """`time_calls` for several `(compiled, state, extra)` at once, called in turn (one call of
    each per round), so that a slow spell of a shared machine falls on all of them alike and
    their ratios hold. Rounds after the first timed one start only while `deadline` allows.
    Returns each run's last state and call times."""
    import jax

    states = [state for _, state, _ in runs]
    times: list[list[float]] = [[] for _ in runs]
    for r in range(warmup + repeats):
        if r > warmup and deadline is not None and deadline.passed():
            break
        for i, (compiled, _, extra) in enumerate(runs):
            t = time.perf_counter()
            out = compiled(states[i], *extra)
            jax.block_until_ready(out)
            if r >= warmup:
                times[i].append(time.perf_counter() - t)
            states[i] = out[0] if isinstance(out, tuple) else out
    return states, times


def start_program(name: str, fn: Callable, *args: Any) -> Program:
    """A program that makes a timed program's first state (`trainer.init`, an env's `reset`) from
    concrete `args`, to compile with the others before any timing starts. Jitted at first use
    instead, each case's start compiled inside the measuring, one after another, while the time
    budget ran (on an H100 on 2026-12-21 `scaling`'s 8,192-env case had not reported 80 s after
    the 2048-env cases)."""
    return Program(name, fn, args, donate=())


def trainer_programs(name: str, trainer: Any) -> tuple[Program, Program]:
    """A trainer's `iterations` (from its `init`'s abstract state, with its demos) and the
    `start_program` of that `init` (key 0, its demos)."""
    import jax

    start = start_program(f"{name}/init", trainer.init, jax.random.key(0), trainer.demos)
    return Program(name, trainer.iterations, (jax.eval_shape(start.fn, *start.args), trainer.demos)), start


def env_step_programs(name: str, reset: Callable, step_run: Callable) -> tuple[Program, Program]:
    """`throughput.env_step_program`'s scan of env.step (from `reset`'s abstract state, key 2)
    and the `start_program` of `reset` (key 1)."""
    import jax

    start = start_program(f"{name}/reset", reset, jax.random.key(1))
    return Program(name, step_run, (jax.eval_shape(reset, *start.args), jax.random.key(2))), start


def timed_run(program: Program, start: Program) -> tuple[Callable, Any, tuple]:
    """A `time_in_turn` entry: `program` compiled, from a fresh state of its compiled `start`,
    called with the rest of the arguments it was compiled for (a trainer's demos, env.step's key)."""
    return program.compiled, start.compiled(*start.args), program.args[1:]


def median(xs: Sequence[float]) -> float:
    xs = sorted(xs)
    n = len(xs)
    return float("nan") if n == 0 else (xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2]))


class Deadline:
    """A wall-clock budget: cases that would start after it are recorded as skipped, not run."""

    def __init__(self, seconds: float):
        self.end = time.monotonic() + seconds if seconds > 0 else math.inf

    def left(self) -> float:
        return self.end - time.monotonic()

    def passed(self) -> bool:
        return self.left() <= 0


def run_plan(plan: Callable[[dict], tuple[list[Program], Callable[[Deadline], dict]]], s: dict) -> dict:
    """A benchmark on its own: build its programs, compile them, then measure within `budget_s`."""
    programs, measure = plan(s)
    t = time.perf_counter()
    compile_programs(programs, s["compile_workers"])
    compile_wall = time.perf_counter() - t
    result = measure(Deadline(s["budget_s"]))
    result["compile_wall_s"] = compile_wall
    result["compile_s"] = {p.name: p.compile_s for p in programs}
    return result


def jsonable(v: Any) -> Any:
    """Plain JSON types; NaN/inf as strings."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, float):
        return v if math.isfinite(v) else str(v)
    if isinstance(v, (str, int, bool)) or v is None:
        return v
    try:
        import numpy as np

        arr = np.asarray(v)
        if arr.size == 1:
            return jsonable(arr.reshape(()).item())
        return jsonable(arr.tolist())
    except Exception:
        return str(v)


def write_json(path: Path, obj: Any) -> None:
    write_atomic(path, json.dumps(jsonable(obj), indent=1) + "\n")


def write_result(out: Path, name: str, result: dict, markdown: Callable[[dict], str]) -> str:
    """Write a benchmark's `out/<name>.json`, then `markdown(result)` as `out/<name>.md` (each
    whole; the JSON first, so a failing summary keeps the figures); return the markdown."""
    write_json(out / f"{name}.json", result)
    md = markdown(result)
    write_atomic(out / f"{name}.md", md + "\n")
    return md


def save_progress(s: dict, name: str, result: dict, running: str) -> None:
    """Write what is measured so far as out/<name>.json, marked `incomplete` with what was still
    running, so a command cut off by its time limit keeps it; `main` overwrites it at the end."""
    write_json(Path(s["out"]) / f"{name}.json", dict(result, incomplete=running))


def fmt(x: Any, spec: str = ",.0f") -> str:
    """A number for a table; '—' for missing or non-finite."""
    if isinstance(x, (int, float)) and math.isfinite(x):
        return format(x, spec)
    return "—"


def table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def machine_line(meta: dict) -> str:
    v = meta["versions"]
    return (
        f"Device: {meta['device_kind']} ({meta['platform']}, {meta['device_count']} device(s), {meta['cpu_count']} CPU cores); "
        f"jax {v['jax']}, brax {v['brax']}, mujoco {v['mujoco']}; git {meta['git_revision']}; {meta['utc']}."
    )


def main(module: Any, name: str, argv: Optional[Sequence[str]] = None) -> int:
    """Parse settings, run `module.run`, write out/<name>.json and .md, print the markdown."""
    git_revision()  # fixed now, so that the files name the code the run started with
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        settings = parse_settings(argv, module.PRESETS, name)
    except UsageError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    result = module.run(settings)
    out = Path(settings["out"])
    print(write_result(out, name, result, module.markdown), flush=True)
    return 0
