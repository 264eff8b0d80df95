"""Kill the training CLI with SIGKILL at random times, resume it, and compare with a clean run.

    python benchmarks/kill_resume.py [--trials 5] [--kills 2] [--seed 0] [--out DIR] [OVERRIDE ...]

First two uninterrupted runs: the reference, and a second one, timed with the compile cache
warm (it must match the reference too). Then each trial starts the same run, SIGKILLs it after
a random delay (uniform in 10-100% of the warm run's wall time), resumes it
with `python -m lfnd_jax.train resume=RUN_DIR`, kills that too (`--kills` times in all), and
lets the last resume finish (a process killed before it made its run directory is started
again with the original command instead). A trial passes if its `metrics.csv` and `final_params.msgpack` are
byte-identical to the reference's. Prints one line per trial and `N/N trials passed`; exit
code 1 if any failed.
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ["env=inverted_pendulum", "env.backend=generalized", "size=tiny", "num_timesteps=8e4", "size.num_evals=10"]


def start(args: list, log: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.expanduser("~/.cache/lfnd_jax/jax"))
    env.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    with log.open("a") as f:
        return subprocess.Popen([sys.executable, "-m", "lfnd_jax.train", *args], stdout=f, stderr=subprocess.STDOUT, cwd=ROOT, env=env)


def checkpoints(run_dir: Path) -> list:
    ckpt = run_dir / "checkpoints"
    return sorted(int(p.name) for p in ckpt.iterdir() if p.name.isdigit()) if ckpt.is_dir() else []


def identical(run_dir: Path, reference: Path) -> bool:
    """The run's metrics and final parameters are byte-identical to the reference's."""
    names = ("metrics.csv", "final_params.msgpack")
    return all((run_dir / n).is_file() and (run_dir / n).read_bytes() == (reference / n).read_bytes() for n in names)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--kills", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="work directory (default: a temporary one, removed)")
    parser.add_argument("overrides", nargs="*", default=DEFAULT)
    opts = parser.parse_args()
    out = opts.out or Path(tempfile.mkdtemp(prefix="kill_resume_"))
    out.mkdir(parents=True, exist_ok=True)
    rng = random.Random(opts.seed)

    reference, warm = out / "reference", out / "warm"
    for run_dir in (reference, warm):
        shutil.rmtree(run_dir, ignore_errors=True)
        t = time.time()
        if start(opts.overrides + [f"run_dir={run_dir}"], out / f"{run_dir.name}.log").wait() != 0:
            print(f"uninterrupted run failed; see {out / run_dir.name}.log")
            return 1
        wall = time.time() - t
    print(
        f"reference: {' '.join(opts.overrides)}: checkpoints {checkpoints(reference)}; "
        f"second uninterrupted run {wall:.1f} s, identical: {identical(warm, reference)}"
    )

    passed = 0
    for trial in range(opts.trials):
        run_dir, log = out / f"trial{trial}", out / f"trial{trial}.log"
        shutil.rmtree(run_dir, ignore_errors=True)
        log.unlink(missing_ok=True)
        proc = start(opts.overrides + [f"run_dir={run_dir}"], log)
        kills = []
        for _ in range(opts.kills):
            delay = rng.uniform(0.1, 1.0) * wall
            try:
                proc.wait(timeout=delay)
                kills.append(f"finished before {delay:.1f} s")
            except subprocess.TimeoutExpired:
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait()
                kills.append(f"killed at {delay:.1f} s (checkpoints {checkpoints(run_dir)})")
            # What a job scheduler would rerun: resume once the run directory exists, else the
            # original command (a kill during start-up can come before it is made).
            resumable = (run_dir / "config.yaml").is_file()
            proc = start([f"resume={run_dir}"] if resumable else opts.overrides + [f"run_dir={run_dir}"], log)
            kills[-1] += "" if resumable else ", no run directory yet: restarted"
        code = proc.wait()
        same = identical(run_dir, reference)
        ok = code == 0 and same
        passed += ok
        verdict = "PASS" if ok else f"FAIL (exit {code}, identical files: {same}; see {log})"
        print(f"trial {trial + 1}: {'; '.join(kills)}; resumed to the end: {verdict}")
    print(f"{passed}/{opts.trials} trials passed")
    if opts.out is None:
        shutil.rmtree(out, ignore_errors=True)
    return 0 if passed == opts.trials else 1


if __name__ == "__main__":
    sys.exit(main())
