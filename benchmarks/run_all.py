"""Run every benchmark of a preset: `python -m benchmarks.run_all preset=cpu|gpu out=DIR [budget_s=...]`.

Order: `compile` first (its child processes must find the device unused), then `throughput`,
`scaling`, `seeds`. Each gets a share of `budget_s` (cases that would start after it are
recorded as skipped; what already compiled still runs). After each benchmark, DIR/benchmarks.json
(all results) and DIR/SUMMARY.md (their markdown) are rewritten, so a run cut short keeps what
it measured. A benchmark that raises is recorded with its traceback; the exit code is then 1.
"""

from __future__ import annotations

import sys
import time
import traceback
from pathlib import Path

from benchmarks import common
from benchmarks import compile as compile_bench
from benchmarks import scaling, seeds, throughput

BENCHMARKS = {"compile": compile_bench, "throughput": throughput, "scaling": scaling, "seeds": seeds}
# Fraction of budget_s each benchmark may start cases in (the rest of what it started runs on).
SHARES = {"compile": 0.2, "throughput": 0.35, "scaling": 0.25, "seeds": 0.2}
PRESETS = {
    "cpu": dict(benchmarks=list(BENCHMARKS), budget_s=0.0),
    "gpu": dict(benchmarks=list(BENCHMARKS), budget_s=400.0),
}


def run(s: dict) -> tuple[dict, bool]:
    """All of `s['benchmarks']`; returns the combined results and whether every one finished."""
    out = Path(s["out"])
    combined = dict(preset=s["preset"], settings=s, git_revision=common.git_revision(), results={}, errors={}, wall_s={})
    ok = True
    t_all = time.perf_counter()
    for name in s["benchmarks"]:
        if name not in BENCHMARKS:
            raise common.UsageError(f"unknown benchmark {name!r}; valid: {', '.join(BENCHMARKS)}")
        module = BENCHMARKS[name]
        settings = common.parse_settings([f"preset={s['preset']}", f"out={out}"], module.PRESETS, name)
        if "budget_s" in settings and s["budget_s"] > 0:
            settings["budget_s"] = SHARES[name] * s["budget_s"]
        print(f"[run_all] {name} ...", file=sys.stderr, flush=True)
        t = time.perf_counter()
        try:
            result = module.run(settings)
            combined["results"][name] = result
            common.write_json(out / f"{name}.json", result)
            (out / f"{name}.md").write_text(module.markdown(result) + "\n")
        except Exception as err:  # recorded; the driver exits 1 at the end
            ok = False
            combined["errors"][name] = dict(error=f"{type(err).__name__}: {err}", traceback=traceback.format_exc())
            print(f"[run_all] {name} FAILED: {type(err).__name__}: {err}", file=sys.stderr, flush=True)
        combined["wall_s"][name] = time.perf_counter() - t
        combined["wall_s"]["total"] = time.perf_counter() - t_all
        common.write_json(out / "benchmarks.json", combined)
        (out / "SUMMARY.md").write_text(summary(combined) + "\n")
    return combined, ok


def summary(c: dict) -> str:
    """The markdown of every benchmark that finished, its wall time, and any errors."""
    parts = [f"# Benchmarks, preset={c['preset']} (git {c['git_revision']})", ""]
    for name, result in c["results"].items():
        parts += [BENCHMARKS[name].markdown(result), f"\n({name}: {c['wall_s'][name]:.0f} s wall)", ""]
    for name, e in c["errors"].items():
        parts += [f"### {name}: FAILED", "", "```", e["traceback"][-2000:], "```", ""]
    parts.append(f"Total wall time: {c['wall_s'].get('total', 0):.0f} s.")
    return "\n".join(parts)


def main(argv=None) -> int:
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
