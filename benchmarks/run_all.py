"""Run every benchmark of a preset: `python -m benchmarks.run_all preset=cpu|gpu out=DIR [budget_s=...]`.

Order: `compile` first (its child processes must find the device unused); then the programs of
`throughput`, `seeds` and `scaling` are all built and compiled together, `compile_workers` at a
time (on a many-core host this costs about the longest compile instead of their sum), and
measured in that order. Cases that would start after `budget_s` (from the driver's start; 0:
none) are recorded as skipped. After each benchmark DIR/benchmarks.json (all results) and
DIR/SUMMARY.md (their markdown) are rewritten, so a run cut short keeps what it measured. A
benchmark that raises is recorded with its traceback and the exit code is 1.
"""

from __future__ import annotations

import sys
import time
import traceback
from pathlib import Path

from benchmarks import common
from benchmarks import compile as compile_bench
from benchmarks import scaling, seeds, throughput
from lfnd_jax.files import write_atomic
from lfnd_jax.provenance import git_revision

BENCHMARKS = {"compile": compile_bench, "throughput": throughput, "seeds": seeds, "scaling": scaling}
PRESETS = {
    "cpu": dict(benchmarks=list(BENCHMARKS), budget_s=0.0, compile_workers=2),
    "gpu": dict(benchmarks=list(BENCHMARKS), budget_s=420.0, compile_workers=12),
}


def _failed(combined: dict, name: str, err: BaseException) -> None:
    combined["errors"][name] = dict(error=f"{type(err).__name__}: {err}", traceback="".join(traceback.format_exception(err)))
    print(f"[run_all] {name} FAILED: {type(err).__name__}: {err}", file=sys.stderr, flush=True)


def run(s: dict) -> tuple[dict, bool]:
    """All of `s['benchmarks']` at the preset's settings; (combined results, every one finished)."""
    unknown = [n for n in s["benchmarks"] if n not in BENCHMARKS]
    if unknown:
        raise common.UsageError(f"unknown benchmark(s) {', '.join(unknown)}; valid: {', '.join(BENCHMARKS)}")
    out = Path(s["out"])
    deadline = common.Deadline(s["budget_s"])
    t_all = time.perf_counter()
    combined = dict(preset=s["preset"], settings=s, git_revision=git_revision(), results={}, errors={}, wall_s={})
    settings = {n: common.parse_settings([f"preset={s['preset']}", f"out={out}"], BENCHMARKS[n].PRESETS, n) for n in s["benchmarks"]}

    def save(name: str, result: dict, started: float) -> None:
        common.write_result(out, name, result, BENCHMARKS[name].markdown)
        combined["results"][name] = result
        combined["wall_s"][name] = time.perf_counter() - started

    def checkpoint() -> None:
        combined["wall_s"]["total"] = time.perf_counter() - t_all
        common.write_json(out / "benchmarks.json", combined)
        write_atomic(out / "SUMMARY.md", summary(combined) + "\n")

    if "compile" in settings:
        print("[run_all] compile ...", file=sys.stderr, flush=True)
        t = time.perf_counter()
        try:
            save("compile", compile_bench.run(settings["compile"]), t)
        except Exception as err:
            _failed(combined, "compile", err)
        checkpoint()

    planned, programs = {}, []
    t = time.perf_counter()
    for name in (n for n in s["benchmarks"] if n != "compile"):
        try:
            planned[name] = BENCHMARKS[name].plan(settings[name])
            programs += [(name, p) for p in planned[name][0]]
        except Exception as err:
            _failed(combined, name, err)
    print(f"[run_all] compiling {len(programs)} programs, {s['compile_workers']} at a time ...", file=sys.stderr, flush=True)
    errors = common.compile_programs([p for _, p in programs], s["compile_workers"], raise_errors=False)
    combined["compile_all"] = dict(wall_s=time.perf_counter() - t, programs={p.name: p.compile_s for _, p in programs})
    for (name, _), err in zip(programs, errors):
        if err is not None and name in planned:
            _failed(combined, name, err)
            del planned[name]
    checkpoint()

    for name, (_, measure) in planned.items():
        print(f"[run_all] {name} ...", file=sys.stderr, flush=True)
        t = time.perf_counter()
        try:
            save(name, measure(deadline), t)
        except Exception as err:
            _failed(combined, name, err)
        checkpoint()
    return combined, not combined["errors"]


def summary(c: dict) -> str:
    """The markdown of every benchmark that finished, its wall time, and any errors."""
    parts = [f"# Benchmarks, preset={c['preset']} (git {c['git_revision']})", ""]
    if "compile_all" in c:
        parts += [f"Building and compiling the {len(c['compile_all']['programs'])} programs of the in-process benchmarks together: "
                  f"{c['compile_all']['wall_s']:.0f} s wall.", ""]
    for name, result in c["results"].items():
        parts += [BENCHMARKS[name].markdown(result), f"\n({name}: {c['wall_s'][name]:.0f} s wall, compile excluded)", ""]
    for name, e in c["errors"].items():
        parts += [f"### {name}: FAILED", "", "```", e["traceback"][-2000:], "```", ""]
    parts.append(f"Total wall time: {c['wall_s'].get('total', 0):.0f} s.")
    return "\n".join(parts)


def main(argv=None) -> int:
    git_revision()  # fixed now, so that the files name the code the run started with
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        s = common.parse_settings(argv, PRESETS, "run_all")
        combined, ok = run(s)
    except common.UsageError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(summary(combined), flush=True)
    print(f"[run_all] wrote {Path(s['out']) / 'benchmarks.json'} and {Path(s['out']) / 'SUMMARY.md'}", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
