"""Which code produced a result: the git revision recorded in run, sweep and benchmark files."""

from __future__ import annotations

import functools
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@functools.lru_cache(maxsize=None)
def git_revision() -> str:
    """`LFND_GIT_REVISION` if set (a copy of the code without `.git`, e.g. from `git archive`),
    else HEAD of the checkout the package runs from, with `+dirty` for uncommitted changes to
    tracked files; "unknown" when neither is available.

    Fixed at the first call, which the entry points make when they start: a commit that lands
    while a long run trains does not relabel the run's results."""
    if os.environ.get("LFND_GIT_REVISION"):
        return os.environ["LFND_GIT_REVISION"]
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
        return rev + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
