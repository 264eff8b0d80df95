"""`python -m experiments.summarize OUT_DIR`: one table of the run directories under OUT_DIR.

Reads each `OUT_DIR/<name>/summary.json` written by `python -m lfnd_jax.train` and writes
`OUT_DIR/results.json` and `OUT_DIR/results.md`: per run, the final, max and mean (over the
learning curve, the paper's Table 1 statistic) eval return, the env steps and the training SPS.
A run without a summary (crashed or cut off) is listed with its last log line.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from lfnd_jax.files import write_atomic


def summarize_run(run_dir: Path) -> dict:
    """The row of one run directory."""
    path = run_dir / "summary.json"
    if not path.exists():
        log = run_dir / "log.txt"
        lines = log.read_text().strip().splitlines() if log.exists() else []
        return dict(name=run_dir.name, status="no summary", last_line=lines[-1] if lines else "")
    s = json.loads(path.read_text())
    returns = [e["eval_return"] for e in s["evals"]]
    return dict(
        name=run_dir.name,
        status="done",
        env=s["env"],
        method=s["method"],
        algo=s["algo"],
        seed=s["seed"],
        device=s["device"],
        env_steps=s["env_steps"],
        train_sps=s["train_sps"],
        final_return=returns[-1],
        max_return=max(returns),
        mean_return=sum(returns) / len(returns),
        eval_returns=returns,
    )


def markdown(rows: list[dict]) -> str:
    """The rows as a markdown table (runs that did not finish at the end)."""
    lines = [
        "| run | env | algo | method | seed | env steps | train SPS | final eval | max eval | mean eval (curve) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["status"] == "done":
            lines.append(
                f"| {r['name']} | {r['env']} | {r['algo']} | {r['method']} | {r['seed']} | {r['env_steps']:,} | "
                f"{r['train_sps']:,.0f} | {r['final_return']:.1f} | {r['max_return']:.1f} | {r['mean_return']:.1f} |"
            )
    lines += [f"| {r['name']} | {r['status']}: {r['last_line']} |" for r in rows if r["status"] != "done"]
    devices = sorted({r["device"] for r in rows if r["status"] == "done"})
    return "\n".join(lines) + (f"\n\nDevice: {', '.join(devices)}.\n" if devices else "\n")


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m experiments.summarize OUT_DIR", file=sys.stderr)
        return 2
    out = Path(argv[0])
    runs = sorted(p for p in out.iterdir() if p.is_dir()) if out.is_dir() else []
    if not runs:
        print(f"error: no run directories under {out}", file=sys.stderr)
        return 2
    rows = [summarize_run(p) for p in runs]
    write_atomic(out / "results.json", json.dumps(rows, indent=1))
    table = markdown(rows)
    write_atomic(out / "results.md", table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
