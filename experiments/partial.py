"""A sweep program stopped by its time budget, kept so that the next command continues it.

A program (`programs.Program`) that its `time_budget_s` or the sweep's `deadline_s` stops after
k of its evaluations keeps, before it evaluates its k policies (so that a process killed during
that evaluation loses none of its training), everything the rest of its training needs: the
[set, seed]-batched train states after chunk k (parameters, optimiser states, normaliser, env
states, PRNG keys, iteration counter), the iteration metrics and the k policy snapshots; then it
writes its curves so far (marked `stopped_early`). They go into
`GROUP_DIR/.partial/<fingerprint>/` as an orbax checkpoint (`lfnd_jax.checkpoint`: written to a
temporary folder and renamed, so a killed process leaves the last whole one). A later sweep with
the same program, the same runs in it and the same code (git revision) restores them and trains
chunks k+1, ... only: a chunk is a pure function of the states, so the curves are those of an
uninterrupted run. A program that finishes removes its partial. The folder is hidden from the
reports (they read a group's `*.json`), and it can be large (every env's state): leave it out of
archives of results (`tar --exclude=.partial`).
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path
from typing import Any, NamedTuple, Optional, Sequence

import jax

from lfnd_jax import checkpoint
from lfnd_jax.config import ConfigError
from lfnd_jax.files import write_atomic
from lfnd_jax.provenance import git_revision

DIR = ".partial"
PROGRESS = "progress.json"  # evaluations done and training seconds, written after the checkpoint


def fingerprint(program_key: str, runs: Sequence[tuple[str, str]], seeds: int, demo_source: str) -> str:
    """What a partial must match to be continued: the program's config (`programs.program_key`),
    its (variant, group) runs in order, the seeds, where the demo sets came from and the code."""
    text = json.dumps([program_key, list(runs), seeds, demo_source, git_revision()])
    return hashlib.sha1(text.encode()).hexdigest()[:16]


class Saved(NamedTuple):
    """A stopped program's training so far, as `programs.run_program` continues it."""

    states: Any  # after the last chunk, leading axes [set, seed]
    iteration: dict  # the chunks' iteration metrics, concatenated on axis 2
    snapshots: Any  # one policy snapshot per evaluation done, stacked on axis 2
    evals_done: int
    train_seconds: float


def location(group_dir: Path, key: str) -> Path:
    """The folder of the partial with fingerprint `key` (in the program's first group)."""
    return Path(group_dir) / DIR / key


def save(where: Path, label: str, saved: Saved) -> None:
    """Keep `saved` (what `programs.run_program` hands its `on_stop`) at `where`, and its progress
    beside it (`rest_seconds` reads it without restoring the states)."""
    mngr = checkpoint.manager(where, keep=1)
    state = dict(states=saved.states, iteration=saved.iteration, snapshots=saved.snapshots)
    host = dict(label=label, train_seconds=saved.train_seconds)
    checkpoint.save(mngr, saved.evals_done, state, host)  # step: evaluations done
    mngr.wait_until_finished()
    mngr.close()
    write_atomic(Path(where) / PROGRESS, json.dumps(dict(host, evals_done=saved.evals_done)))


def rest_seconds(where: Path, num_evals: int, margin: float = 1.5) -> Optional[float]:
    """Training seconds the partial at `where` still needs for its `num_evals` evaluations, from
    its seconds per chunk so far, times `margin` (the card's load changes between commands: on an
    H200 on 2026-12-23 humanoidstandup × PPO programs trained at 14.0-15.1 thousand env steps/s
    per 3 runs with four processes on the card, faster once fewer were left); None when there is
    none to continue."""
    path = Path(where) / PROGRESS
    if not path.is_file():
        return None
    progress = json.loads(path.read_text())
    done = progress["evals_done"]
    return margin * progress["train_seconds"] / done * (num_evals - done) if done else None


def load(where: Path, compiled, log=print) -> Optional[Saved]:
    """The partial at `where` for `compiled` (a `programs.Compiled`), or None when there is none;
    one that does not fit the program is reported through `log` and trained from the start."""
    if not checkpoint.directory(where).is_dir():
        return None
    mngr = checkpoint.manager(where, keep=1, create=False)
    try:
        steps = mngr.all_steps()
        if not steps:
            return None
        done = max(steps)
        _, (metrics, snapshot) = compiled.chunk.out_info
        like = dict(
            states=compiled.init.out_info,
            iteration=jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape[:2] + (done * x.shape[2],) + x.shape[3:], x.dtype), metrics),
            snapshots=jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape[:2] + (done,) + x.shape[2:], x.dtype), snapshot),
        )
        state, host = checkpoint.restore(mngr, done, like)
    except ConfigError as err:
        log(f"{where}: not continued, trained from the start ({err})")
        return None
    finally:
        mngr.close()
    return Saved(state["states"], state["iteration"], state["snapshots"], done, float(host["train_seconds"]))


def remove(where: Path) -> None:
    """Drop the partial at `where` (its program has finished)."""
    shutil.rmtree(where, ignore_errors=True)

