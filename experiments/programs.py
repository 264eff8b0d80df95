"""The sweeps' training programs: each variant's seeds, demo sets and weightings `vmap`-ed in
one program (`Program`: init, a chunk of iterations looped on the host, one evaluation of every
chunk's policy), the programs compiled in the background, run, and their results written as
`python -m experiments.sweep` describes (`sweep_groups`; also `experiments.noise_ratio`'s).
`train_seeds` and `train_sets` are the same programs for other studies (noise identification).

Imports jax, flax and brax, which take seconds: the CLIs import this module only after their
options (`experiments.options`) are checked.
"""

from __future__ import annotations

import fcntl
import functools
import json
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, NamedTuple, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from experiments import partial
from experiments.options import SweepConfig, Variant
from lfnd_jax import config as config_lib
from lfnd_jax import demos as demos_lib
from lfnd_jax.demos import POLICY_DIR, Demonstrations, describe, digest, load_demos
from lfnd_jax.envs import make_env
from lfnd_jax.files import write_atomic
from lfnd_jax.host_loop import Pending, train_return_text, wait_for
from lfnd_jax.provenance import git_revision
from lfnd_jax.trainer import make_trainer
from lfnd_jax.weighting import WeightSpec, method_form, weight_spec

ITERATION_STATS = ("train_episode_return", "demo_weight_mean", "demo_weight_pos_frac", "demo_auroc")


def set_path(group_dir: Path, noise_ratio: float, demo_seed: int) -> Path:
    """Where a group's regenerated set is kept (its record beside it, `.json`)."""
    return group_dir / f"demos_nr{noise_ratio:g}_seed{demo_seed}.npz"


def demo_set(
    cfg: SweepConfig, noise_ratio: Optional[float], env, backend: str, group_dir: Path, episode_length: int, log=print, wait: bool = True
) -> Optional[Demonstrations]:
    """The env's shipped set (`noise_ratio` None), or one regenerated at `noise_ratio` from the
    shipped policies (or `cfg.policies`') with `cfg.demo_seed`, saved in (and reloaded from)
    `group_dir`, with its `describe` record (and the device that made it) as a `.json` beside it.
    Processes that need the same set (a study's cells side by side, each one variant) take turns
    on a lock file beside it: one generates it, the others wait and load it. Each generating it
    compiles the same rollouts at once: on an H100 machine on 2026-12-23 four noise-ratio
    processes (beside two others), each generating the same three sets, began their programs'
    compiles about 430 s into a 515 s deadline (10-21 s in once the sets were on disk). With
    `wait` False, None instead of waiting while another process holds the lock."""
    if noise_ratio is None:
        return load_demos(cfg.env, env.observation_size, env.action_size, episode_length)
    path = set_path(group_dir, noise_ratio, cfg.demo_seed)
    lock_path = path.with_suffix(".lock")
    with open(lock_path, "a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not wait:
                return None
            log(f"{group_dir.name}: waiting for another process to write or load {path.name}")
            fcntl.flock(lock, fcntl.LOCK_EX)
        if path.exists():
            demos = load_demos(path, env.observation_size, env.action_size, episode_length)
        else:
            demos = regenerate_set(cfg, noise_ratio, backend, path, episode_length, log)
        # The set is on disk, so the lock has done its work: a process that opens the path later
        # (making the file anew) finds the set and loads it. Two loaders may race to remove it.
        lock_path.unlink(missing_ok=True)
        return demos


def regenerate_set(cfg: SweepConfig, noise_ratio: float, backend: str, path: Path, episode_length: int, log=print) -> Demonstrations:
    """`demo_set`'s set at `noise_ratio`, generated into `path`, and its record beside it; a record
    already there (the set removed, e.g. in a clone of committed results) is kept, and a set that
    differs from it is told."""
    from lfnd_jax.demos.__main__ import DemosConfig, make_demos

    policies = Path(cfg.policies) if cfg.policies else POLICY_DIR / cfg.env
    demos_cfg = DemosConfig(
        env=cfg.env, backend=backend, noise_ratio=noise_ratio, seed=cfg.demo_seed, episode_length=episode_length,
        expert=str(policies / "expert.msgpack"), immature=str(policies / "immature.msgpack"), out=str(path),
    )
    started = time.time()
    demos = make_demos(demos_cfg)[0]
    group = path.parent.name
    log(f"{group}: {path.name} generated in {time.time() - started:.1f} s")
    # A set remade with the same jax on the same machine's CPU is bit for bit the same, one remade
    # with another jax or on another CPU is not, and on a GPU only --xla_gpu_deterministic_ops=true
    # made it the same (one H200): results/set_reproducibility_h200_20261224/.
    made_with = dict(generated_on=jax.devices()[0].device_kind, jax=jax.__version__, xla_flags=os.environ.get("XLA_FLAGS", ""))
    record_path = path.with_suffix(".json")  # committed in place of the set (.gitignore)
    if record_path.exists():
        recorded = json.loads(record_path.read_text())
        if recorded["digest"] != digest(demos):
            log(
                f"{group}: warning: {path.name} regenerated on {made_with['generated_on']} with jax {made_with['jax']} differs "
                f"from the set in {record_path.name} (made on {recorded['generated_on']} with jax {recorded.get('jax', 'unrecorded')}); "
                "the variants trained now use this one (each result's demo_digest says which)"
            )
    else:
        write_atomic(record_path, json.dumps(dict(describe(demos, path), **made_with, git=git_revision())))
    return demos


def demo_sets(cfg: SweepConfig, groups: Sequence["Group"], env, backend: str, episode_length: int, log=print) -> dict[str, Demonstrations]:
    """`demo_set` of each of `groups`, by group name: first those no other process is
    generating, then, waiting, the rest, so that processes side by side that need the same sets
    (a noise-ratio study's cells) generate different ones at once instead of queueing on the
    first."""
    sets: dict[str, Demonstrations] = {}
    for wait in (False, True):
        for g in groups:
            if g.name not in sets:
                made = demo_set(cfg, g.noise_ratio, env, backend, g.dir, episode_length, log, wait)
                if made is not None:
                    sets[g.name] = made
    return sets


class Program(NamedTuple):
    """One variant's training over [set, seed], as three jitted functions: `init` (on `args`:
    keys, stacked sets, weightings), `chunk` (`Trainer.train_chunk` on the states and `demos`,
    the states donated) and `evaluate` (`Trainer.evaluate_snapshots` on `num_evals` snapshots per
    run). `run_program` loops `chunk` on the host, which is `Trainer.train` (up to float
    rounding) with a progress line per evaluation and a time budget between chunks."""

    init: Callable
    chunk: Callable
    evaluate: Callable
    args: tuple
    demos: Optional[demos_lib.DemoInstances]  # the sets stacked (None for method=rl)
    num_evals: int


class Compiled(NamedTuple):
    """A `Program`'s three functions, compiled (or compiling: `Pending`)."""

    init: Callable
    chunk: Callable
    evaluate: Callable

    def ready_at(self) -> float:
        """`time.time()` when the last of the three had compiled (waits for it)."""
        return max(f.wait() for f in self)


def batched(fn: Callable, in_axes: tuple) -> Callable:
    """`jax.vmap(fn, in_axes)` (each of `in_axes` 0 or None), except on the CPU: there the same
    outputs come from a `lax.map`, one element after another, because an MJX step's cost grows
    faster than its batch (on the 2-core development CPU, 2026-12-18: 6,075 walker2d env steps/s
    at 32 envs, 2,087 at 48 and 2,096 at 96), so `vmap`-ed seeds (3 x 32 envs) trained 2.87x
    slower than one seed after another."""
    if jax.default_backend() != "cpu":
        return jax.vmap(fn, in_axes=in_axes)

    def one_after_another(*args):
        def one(mapped):
            rest = iter(mapped)
            return fn(*(next(rest) if axis == 0 else a for a, axis in zip(args, in_axes)))

        return jax.lax.map(one, tuple(a for a, axis in zip(args, in_axes) if axis == 0))

    return one_after_another


def program(
    train_cfg, env, sets: Optional[Sequence[Demonstrations]], seeds: int, weights: Optional[Sequence[WeightSpec]] = None
) -> Program:
    """Seeds 0..n-1 of one config on every demo set, as one program: the sets' instances stacked
    (same N and T) and passed as an argument, each function `vmap`-ed over seeds, then sets
    (`batched`: on the CPU a `lax.map` instead of each `vmap`), outputs with leading axes [set,
    seed]; `sets=None` (method=rl) trains the seeds once, as one set without demos. `weights`
    (lfnd, lfnd_now), one per set, is each set's weighting in place of the config's, so runs that
    differ only in their weighting share the program."""
    trainer = make_trainer(train_cfg, env)
    keys = jnp.stack([jax.random.key(s) for s in range(seeds)])
    init_seeds = batched(trainer.init, (0, None, None))
    chunk_seeds = batched(trainer.train_chunk, (0, None))
    evaluate = jax.jit(batched(batched(trainer.evaluate_snapshots, (0, 0, 0)), (0, 0, 0)))
    if sets is None:
        init = jax.jit(lambda k, d, w: jax.tree.map(lambda x: x[None], init_seeds(k, None, None)))
        chunk = jax.jit(batched(chunk_seeds, (0, None)), donate_argnums=0)
        return Program(init, chunk, evaluate, (keys, None, None), None, trainer.schedule.num_evals)
    stacked = demos_lib.stack([trainer.instances(d) for d in sets])
    specs = None if weights is None else jax.tree.map(lambda *x: jnp.stack(x), *weights)
    init = jax.jit(batched(init_seeds, (None, 0, None if specs is None else 0)))
    chunk = jax.jit(batched(chunk_seeds, (0, 0)), donate_argnums=0)
    return Program(init, chunk, evaluate, (keys, stacked, specs), stacked, trainer.schedule.num_evals)


def weight_spec_of(train_cfg) -> Optional[WeightSpec]:
    """The weighting a joint method's config trains with (None for the other methods)."""
    m = train_cfg.method
    if m.name not in config_lib.JOINT_METHODS:
        return None
    return weight_spec(method_form(m), m.delta)


def program_key(train_cfg) -> str:
    """Configs with equal keys train in one program: equal up to the weighting (form, delta,
    lfnd vs lfnd_now), which is data (`weight_spec_of`)."""
    if train_cfg.method.name not in config_lib.JOINT_METHODS:
        return repr(train_cfg)
    method = replace(train_cfg.method, name="joint", weighting="", delta=0.0)
    return repr(replace(train_cfg, method=method))


def compile_all(programs: Sequence[Program], workers: int, compiler_options: Optional[dict] = None) -> list[Compiled]:
    """Start AOT-compiling the programs' functions in the background, `workers` tasks at a time
    (per program its shapes, then `init`, `chunk` and `evaluate`, queued in the order the
    programs run), and return them at once as `Pending` functions. So a program trains as soon
    as its `init` and `chunk` have compiled, while its `evaluate`, needed only after its
    training, and the later programs compile beside it: the host is idle while a GPU trains
    (before 2026-12-22 each program's three were compiled one after another, and every program
    before the first trained). Tracing holds the GIL, XLA's compiles do not. On the 2-core
    development CPU (2026-12-22, walker2d il + rl, `size=cpu`, one run each) the six functions
    compiled in 146.7 s with 2 workers in this order, 160.7 s by the earlier one (6 workers);
    `sweep_groups` waits for all of them there before training (the CPU has no idle cores)."""
    pool = ThreadPoolExecutor(max(1, workers))
    build = lambda fn, *args: fn.lower(*args).compile(compiler_options)

    def shapes(p: Program) -> tuple[Any, Any]:
        states = jax.eval_shape(p.init, *p.args)
        _, (_, snapshot) = jax.eval_shape(p.chunk, states, p.demos)
        return states, jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape[:2] + (p.num_evals,) + x.shape[2:], x.dtype), snapshot)

    compiled = []
    for p in programs:
        shaped = pool.submit(shapes, p)  # queued before the tasks that wait for it: no deadlock
        compiled.append(Compiled(
            Pending(pool, lambda p=p: build(p.init, *p.args)),
            Pending(pool, lambda p=p, shaped=shaped: build(p.chunk, shaped.result()[0], p.demos)),
            Pending(pool, lambda p=p, shaped=shaped: build(p.evaluate, *shaped.result()[1])),
        ))
    pool.shutdown(wait=False)  # the submitted compiles go on; the threads end with them
    return compiled


def overlap_compiles(train_while_compiling: Optional[int] = None) -> bool:
    """Whether a sweep trains while its later functions compile (its option
    `train_while_compiling`, 0 or 1; none: not on the CPU, where the training would share the
    cores with the compiles: overlapping them gains little there and slows the chunks that the
    progress lines and `sps` time)."""
    return jax.default_backend() != "cpu" if train_while_compiling is None else bool(train_while_compiling)


class Run(NamedTuple):
    """What `run_program` returns: final states (on the device) and metrics (on the host) as
    `Trainer.train`'s (leading axes [set, seed], curves cut to the evaluations done; None for a
    stopped run not evaluated: `evaluate_stopped`), and its timings."""

    states: Any
    metrics: Optional[dict]
    evals_done: int
    train_seconds: float  # the chunks (compile excluded), those of the run continued included
    eval_seconds: float
    evals_before: int  # evaluations done by the run it continued (`start`), else 0
    compile_wait_seconds: float  # waiting for its functions' compiles (`compile_all`), before the timed calls


def run_program(
    compiled: Compiled, prog: Program, time_budget_s: Optional[float] = None, progress: Optional[Callable[[int, float, dict], None]] = None,
    start: Optional[partial.Saved] = None, on_stop: Optional[Callable[[partial.Saved], None]] = None,
    on_evaluate: Optional[Callable[[int], None]] = None, evaluate_stopped: bool = True,
) -> Run:
    """`init` (or the states of `start`, a run stopped earlier, whose chunks are not run again),
    then `chunk` once per evaluation, each followed by `progress(evaluations done, training
    seconds so far, the chunk's iteration metrics)`; no chunk starts that would end past
    `time_budget_s` of this call's chunks, judged by its slowest chunk so far (its first always
    runs: a deadline's reserve must not lose a chunk's length to the last one), and a run so
    stopped is handed to `on_stop` before its evaluation, so that a process killed while
    evaluating has kept its training (`experiments.partial`). Then every snapshot is evaluated
    in one call (padded with the last to the compiled `num_evals`): on a GPU an evaluation is up
    to an episode of sequential env steps, so evaluating each chunk's policy on its own would
    cost an episode per evaluation (`Trainer.train`); `on_evaluate(snapshots)` is called before
    it (it can take minutes: `evaluation_printer`). With `evaluate_stopped` false, a command
    that another will continue: every run is handed to `on_stop` before its evaluation, a
    finished one too (its evaluation may outlast the command), and a stopped run is not
    evaluated (`metrics` None): the next command evaluates all its snapshots anyway."""
    waited = wait_for(compiled.chunk) if start is not None else wait_for(compiled.init, compiled.chunk)
    if start is None:
        states, per_iter, snapshots, before_s = compiled.init(*prog.args), [], [], 0.0
    else:
        states, per_iter, before_s = jax.device_put(start.states), [start.iteration], start.train_seconds
        snapshots = [jax.tree.map(lambda x: x[:, :, e], start.snapshots) for e in range(start.evals_done)]
    first, train_seconds, slowest = len(snapshots), 0.0, 0.0
    for e in range(first, prog.num_evals):
        if e > first and time_budget_s is not None and train_seconds + slowest > time_budget_s:
            break
        t = time.time()
        states, (metrics, snapshot) = compiled.chunk(states, prog.demos)
        metrics, snapshot = jax.device_get((metrics, snapshot))  # the next chunk donates the states' buffers
        seconds = time.time() - t
        slowest, train_seconds = max(slowest, seconds), train_seconds + seconds
        per_iter.append(metrics)
        snapshots.append(snapshot)
        if progress is not None:
            progress(e + 1, before_s + train_seconds, metrics)
    done = len(snapshots)
    iteration = jax.tree.map(lambda *x: np.concatenate(x, axis=2), *per_iter)
    padded = jax.tree.map(lambda *x: np.stack(x, axis=2), *(snapshots + [snapshots[-1]] * (prog.num_evals - done)))
    if (done < prog.num_evals or not evaluate_stopped) and on_stop is not None:
        on_stop(partial.Saved(states, iteration, jax.tree.map(lambda x: x[:, :, :done], padded), done, before_s + train_seconds))
    if done < prog.num_evals and not evaluate_stopped:
        return Run(states, None, done, before_s + train_seconds, 0.0, first, waited)
    if on_evaluate is not None:
        on_evaluate(done)
    waited += wait_for(compiled.evaluate)
    t = time.time()
    evaluations = jax.device_get(compiled.evaluate(*padded))
    eval_seconds = time.time() - t
    metrics = {"iteration": iteration, "eval": jax.tree.map(lambda x: x[:, :, :done], evaluations)}
    return Run(states, metrics, done, before_s + train_seconds, eval_seconds, first, waited)


def train_sets(train_cfg, env, sets: Optional[Sequence[Demonstrations]], seeds: int, label: Optional[str] = None, log=print):
    """`program` run to the end: (final states, metrics) on the host, leading axes [set, seed];
    with a `label`, a progress line per evaluation (`progress_printer`)."""
    prog = program(train_cfg, env, sets, seeds)
    runs = (1 if sets is None else len(sets)) * seeds
    sched = config_lib.schedule(train_cfg)
    progress, on_evaluate = (None, None) if label is None else (progress_printer(label, sched, runs, log), evaluation_printer(label, sched, runs, log))
    run = run_program(compile_all([prog], 1)[0], prog, progress=progress, on_evaluate=on_evaluate)
    return jax.device_get(run.states), run.metrics


def train_seeds(train_cfg, env, demos: Optional[Demonstrations], seeds: int, label: Optional[str] = None, log=print):
    """`train_sets` on one set (None for method=rl): (final states, metrics), leading axis [seed]."""
    return jax.tree.map(lambda x: x[0], train_sets(train_cfg, env, None if demos is None else [demos], seeds, label, log))


def mean_per_eval(x: np.ndarray) -> np.ndarray:
    """[seed, eval, iteration] -> [seed, eval]: `np.nanmean` over an evaluation's iterations (NaN
    marks an iteration without a value: no episode ended; IL has no rollout at all; an infinite
    value is kept, as a divergence), NaN where all are NaN, without numpy's empty-slice warning."""
    present = ~np.isnan(x)
    count = present.sum(axis=2)
    return np.where(count > 0, np.where(present, x, 0.0).sum(axis=2) / np.maximum(count, 1), np.nan)


def progress_printer(label: str, sched, runs: int, log=print) -> Callable[[int, float, dict], None]:
    """`run_program`'s progress as one line per evaluation: env steps per run, SPS over all the
    program's `runs` (sets x seeds), the training episodes' mean return."""
    steps_per_chunk = sched.iters_per_eval * sched.env_steps_per_iter

    def progress(done: int, seconds: float, metrics: dict) -> None:
        log(
            f"{label}: [{done}/{sched.num_evals}] {done * steps_per_chunk:,} steps per run | "
            f"{runs * done * steps_per_chunk / seconds:,.0f} SPS over {runs} runs | {train_return_text(metrics)}"
        )

    return progress


def evaluation_printer(label: str, sched, runs: int, log=print) -> Callable[[int], None]:
    """`run_program`'s `on_evaluate`: a line saying what its one evaluation call runs."""
    return lambda snapshots: log(
        f"{label}: evaluating its {snapshots} snapshot(s) x {runs} run(s) in one call "
        f"({sched.num_eval_envs} envs, up to {sched.episode_length} steps each)"
    )


def run_variant(
    compiled: Compiled, prog: Program, sched, num_sets: int, seeds: int, time_budget_s: Optional[float] = None,
    progress: Optional[Callable[[int, float, dict], None]] = None, start: Optional[partial.Saved] = None,
    on_stop: Optional[Callable[[partial.Saved], None]] = None, on_evaluate: Optional[Callable[[int], None]] = None,
    evaluate_stopped: bool = True,
) -> tuple[list[dict], Run]:
    """Run one variant's compiled `program` (all seeds on every set; `run_program`, continuing
    `start` if given, `on_stop`, `on_evaluate` and `evaluate_stopped` as there): per set, curves
    as lists [seed][evaluation] (none for a stopped run not evaluated); and the `Run`. `seconds`
    is this call, compile excluded; `train_seconds` and `sps` (training env steps per second over
    all the program's runs) count the chunks of the run it continued too, `evals_before` its
    evaluations; `stopped_early` says that the time budget ended it after
    `evals_done` of `num_evals` evaluations."""
    t = time.time()
    run = run_program(compiled, prog, time_budget_s, progress, start, on_stop, on_evaluate, evaluate_stopped)
    if run.metrics is None:
        return [], run
    seconds = time.time() - t - run.compile_wait_seconds
    done, steps_per_chunk = run.evals_done, sched.iters_per_eval * sched.env_steps_per_iter
    per_eval = lambda x: mean_per_eval(np.asarray(x).reshape(seeds, done, sched.iters_per_eval))
    results = []
    for i in range(num_sets):
        iteration, evaluation = (jax.tree.map(lambda x: x[i], run.metrics[k]) for k in ("iteration", "eval"))
        results.append(dict(
            env_steps=[(e + 1) * steps_per_chunk for e in range(done)],
            eval_return=np.asarray(evaluation["eval_return"]).tolist(),
            eval_return_std=np.asarray(evaluation["eval_return_std"]).tolist(),
            **{k: per_eval(iteration[k]).tolist() for k in ITERATION_STATS if k in iteration},
            seconds=seconds,
            train_seconds=run.train_seconds,
            eval_seconds=run.eval_seconds,
            sps=num_sets * seeds * done * steps_per_chunk / run.train_seconds,
            sets_in_program=num_sets,
            env_steps_per_iter=sched.env_steps_per_iter,
            num_iterations=sched.num_iterations,
            evals_done=done,
            evals_before=run.evals_before,
            num_evals=sched.num_evals,
            stopped_early=done < sched.num_evals,
            time_budget_s=time_budget_s,
        ))
    return results, run


def rollouts_last(programs: list[list[tuple[str, Any]]], variants: dict[str, Variant]) -> list[list[tuple[str, Any]]]:
    """`programs` (each a list of (variant, group) runs) with IL's first, the rest in their order:
    IL has no rollout, so it trains in seconds (walker2d × TRPO on an H100: 1.9 s, its evaluation
    20 s) and a `deadline_s` that the others spend cannot leave it out."""
    return sorted(programs, key=lambda runs: variants[runs[0][0]].train_cfg.method.name != "il")


def program_budget(
    time_budget_s: Optional[float], deadline: Optional[float], now: float, eval_reserve_s: float, rest_s: Optional[float] = None,
) -> tuple[bool, Optional[float]]:
    """(start the next program?, its training seconds or None for no limit): `time_budget_s`, and
    with a wall-clock `deadline` at most what is left of it after the program's `eval_reserve_s`.
    The programs run one after another, so each is given all that is left rather than an even
    share that none might finish in; one cut short continues on a rerun (`experiments.partial`),
    but its evaluation of every snapshot is done again there, so once less than twice
    `eval_reserve_s` is left no program starts (it would be spent mostly on an evaluation that
    the rerun replaces), unless the training it still needs (`rest_s`, for a program continued:
    `partial.rest_seconds`) fits what is left (on an H200 on 2026-12-23 three humanoidstandup
    programs 5-6 chunks of about 20 s from their end were not started with 476 s left, under 2 x
    240 s)."""
    if deadline is None:
        return True, time_budget_s
    left = deadline - now - eval_reserve_s
    if left < eval_reserve_s and (rest_s is None or left < rest_s):
        return False, 0.0
    return True, left if time_budget_s is None else min(time_budget_s, left)


def eval_reserve(configured_s: float, measured: Sequence[tuple[int, float]], runs: int) -> float:
    """Seconds to keep back for the evaluation of a program of `runs` runs (sets x seeds):
    `configured_s` until an evaluation has been measured (by a program of this sweep, or by the
    stopped programs it continues, on this kind of device: `earlier_evaluations`), then twice
    the slowest of those evaluations (`measured`: (runs, seconds) each), scaled up to `runs`
    where it had fewer, plus 10 s for writing. An evaluation costs the same however many chunks
    were trained (the snapshots are padded to `num_evals`), so a measured one is a good guess
    for the next program of the same env; the factor 2 covers the other processes' load on a shared card (an
    evaluation on an H100 took 13-44 s beside one other process, 48-72 s beside three), and the
    measurement replaces a configured reserve sized for the heaviest env (inverted_pendulum's
    POfD on an H200 on 2026-12-22 was not started with 333 s left, under 2 x 180 s, after
    evaluations of 23-34 s)."""
    if not measured:
        return configured_s
    return 2.0 * max(seconds * max(1.0, runs / measured_runs) for measured_runs, seconds in measured) + 10.0


def earlier_evaluations(results: Sequence[dict], device: str) -> list[tuple[int, float]]:
    """(runs, seconds) of the evaluations of the programs stopped early that a sweep continues
    (`results`: the result JSONs already in its groups), measured on a `device` of this kind, for
    `eval_reserve`: without them it would keep back only the configured reserve for their first
    evaluation (on an H100 on 2026-12-22, seven humanoidstandup processes were killed while
    evaluating after the 210 s configured, twice, and lost those commands' training; the first
    command's evaluations had taken 133-344 s). Finished results are left out: copied in from
    another command, they measured another load on the card."""
    return [
        (r["sets_in_program"] * len(r["seeds"]), r["eval_seconds"])
        for r in results if r.get("stopped_early") and r.get("device") == device and "eval_seconds" in r
    ]


def check_same_run(path: Path, before: dict, overrides: list[str], seeds: int) -> None:
    """`ConfigError` naming `path` if the result there is another run's (other trainer overrides
    or seed count) than the one this sweep would write: skipping it as done, or continuing it,
    would file that run's curves under this one's options."""
    then, now = (before.get("overrides"), len(before.get("seeds", []))), (list(overrides), seeds)
    if then != now:
        raise config_lib.ConfigError(
            f"{path}: the result of another run (overrides {then[0]}, {then[1]} seeds; this sweep's: {now[0]}, {now[1]} seeds); "
            "move it away or choose another out="
        )


def demo_facts(demos: Demonstrations) -> dict:
    """A set's average return over all, the clean and the noisy trajectories (None where it has
    none), and its content `digest`."""
    returns, noisy = demos.returns(), demos.noisy
    return dict(
        demo_return_mean=float(returns.mean()),
        demo_return_clean=float(returns[~noisy].mean()) if (~noisy).any() else None,
        demo_return_noisy=float(returns[noisy].mean()) if noisy.any() else None,
        demo_digest=digest(demos),
    )


class Group(NamedTuple):
    """One results directory: its demo set's noise ratio (None: the shipped set) and its variants' files."""

    name: str
    dir: Path
    noise_ratio: Optional[float]


def sweep_group_dirs(cfg: SweepConfig, noise_ratios: Sequence[Optional[float]]) -> list[Group]:
    """The group of each noise ratio (None: the shipped set), `cfg.out/<env>_<algo>[_nr<ratio>]/`, made."""
    groups = []
    for ratio in noise_ratios:
        name = f"{cfg.env}_{cfg.algo}" + ("" if ratio is None else f"_nr{ratio:g}")
        group_dir = Path(cfg.out) / name
        group_dir.mkdir(parents=True, exist_ok=True)
        groups.append(Group(name, group_dir, ratio))
    return groups


def sweep_sets(cfg: SweepConfig, noise_ratios: Sequence[float], variants: dict[str, Variant], log=print) -> list[tuple[Path, Demonstrations]]:
    """The set of each noise ratio's group that `sweep_groups` would train on (generated, with
    its record, where missing), and its file, training nothing: made on one machine (a CPU) for
    another to train on, whose time then goes to training rather than to the rollouts' compiles."""
    _, train_cfg, sched = next(iter(variants.values()))
    env = make_env(cfg.env, train_cfg.env.backend)
    groups = sweep_group_dirs(cfg, noise_ratios)
    sets = demo_sets(cfg, groups, env, train_cfg.env.backend, sched.episode_length, log)
    return [(set_path(g.dir, g.noise_ratio, cfg.demo_seed), sets[g.name]) for g in groups]


def sweep_groups(
    cfg: SweepConfig, noise_ratios: Sequence[Optional[float]], variants: dict[str, Variant], log=print, started: Optional[float] = None
) -> list[Path]:
    """Each of `variants` (the selected ones, as `options.resolved_variants` gives them) on the
    demo set of each noise ratio (None: the env's shipped set), one group directory per set; a variant
    trains the sets whose file is missing in one program (without demos, `rl`, trains once and
    its result is written to each), shared with the variants that differ from it only in their
    weighting (`merge_weightings`). `cfg.deadline_s` counts from `started` (default: now);
    `program_budget` gives each program its time, or none; a program it stops is saved and
    continued by the next sweep (`experiments.partial`). With `cfg.evaluate_stopped` 0 (a
    command that another continues) the programs it stops are saved, not evaluated, so they
    train until `eval_reserve_s` (as configured: it need only cover writing the states) before
    the deadline rather than spending the command's end on an evaluation that the next command
    repeats, and the finished ones are saved before their evaluation too. Returns the
    directories."""
    deadline = None if cfg.deadline_s is None else (time.time() if started is None else started) + cfg.deadline_s
    _, first_cfg, first_sched = next(iter(variants.values()))
    env = make_env(cfg.env, first_cfg.env.backend)
    groups = sweep_group_dirs(cfg, noise_ratios)
    buckets: dict[str, list[tuple[str, Group]]] = {}  # program key -> (variant, group) pairs to train
    earlier: list[dict] = []  # the results already there (earlier_evaluations)
    for name, (_, train_cfg, sched) in variants.items():
        for g in groups:
            path = g.dir / f"{name}.json"
            before = json.loads(path.read_text()) if path.exists() else None
            if before is not None:
                check_same_run(path, before, variants[name].overrides, cfg.seeds)
                earlier.append(before)
            if before is not None and not before.get("stopped_early", False):
                log(f"{g.name}/{name}: done before, skipped")
            else:
                if before is not None:
                    log(f"{g.name}/{name}: stopped early before ({before['evals_done']} of {before['num_evals']} evaluations)")
                key = program_key(train_cfg) if cfg.merge_weightings else name
                buckets.setdefault(key, []).append((name, g))
    needed = {g.name for runs in buckets.values() for _, g in runs}  # a rerun of a finished study loads no set
    sets = demo_sets(cfg, [g for g in groups if g.name in needed], env, first_cfg.env.backend, first_sched.episode_length, log)
    set_facts = {name: demo_facts(demos) for name, demos in sets.items()}  # what every result on the set records
    plans = []
    for runs in rollouts_last(list(buckets.values()), variants):
        _, train_cfg, sched = variants[runs[0][0]]
        if train_cfg.method.name not in config_lib.DEMO_METHODS:
            plans.append((runs, sched, False, program(train_cfg, env, None, cfg.seeds)))
            continue
        joint = train_cfg.method.name in config_lib.JOINT_METHODS
        weights = [weight_spec_of(variants[name].train_cfg) for name, _ in runs] if joint else None
        plans.append((runs, sched, True, program(train_cfg, env, [sets[g.name] for _, g in runs], cfg.seeds, weights)))
    compiling_since = time.time()
    compiled, overlap = compile_all([plan[-1] for plan in plans], cfg.compile_workers), overlap_compiles(cfg.train_while_compiling)
    if plans:
        when = "each trains once its init and chunk have compiled" if overlap else "all compile before the first trains"
        log(f"compiling {len(plans)} program(s), {cfg.compile_workers} functions at a time; {when}")
    if not overlap:
        wait_for(*(f for c in compiled for f in c))
    evaluated = earlier_evaluations(earlier, jax.devices()[0].device_kind)  # (runs, seconds) of each evaluation so far (eval_reserve)
    for (runs, sched, uses_demos, prog), fn in zip(plans, compiled):
        in_program = list(dict.fromkeys(name for name, _ in runs))
        num_sets = len(runs) if uses_demos else 1
        label = f"{runs[0][1].name}/{'+'.join(in_program)}"
        measured = evaluated if cfg.evaluate_stopped else []  # with evaluate_stopped=0 the reserve is only for writing the states
        reserve = eval_reserve(cfg.eval_reserve_s, measured, num_sets * cfg.seeds)
        saved_at = partial.location(runs[0][1].dir, partial.fingerprint(
            program_key(variants[runs[0][0]].train_cfg), [(name, g.name) for name, g in runs], cfg.seeds, f"{cfg.policies}:{cfg.demo_seed}",
        ))
        rest = partial.rest_seconds(saved_at, sched.num_evals)
        start, budget = program_budget(cfg.time_budget_s, deadline, time.time(), reserve, rest)
        if start:
            wait_for(fn.init, fn.chunk)  # its training time counts from when it can train
            start, budget = program_budget(cfg.time_budget_s, deadline, time.time(), reserve, rest)
        if not start:
            for f in fn:
                f.future.cancel()  # unless already compiling
            basis = "measured" if measured else "eval_reserve_s"
            needs = "" if rest is None else f", nor the {rest:.0f} s of training it still needs"
            log(f"{label}: not started, {deadline - time.time():.0f} s left of deadline_s={cfg.deadline_s:g} (less than 2 x {reserve:.0f} s kept back for its evaluation, {basis}{needs})")
            continue
        saved = partial.load(saved_at, fn, log)
        if saved is not None:
            log(f"{label}: continues after evaluation {saved.evals_done} of {sched.num_evals} ({saved_at})")
        most = "" if budget is None else f", at most {budget:.3g} s of it"
        log(f"{label}: trains from {time.time() - compiling_since:.1f} s after the compiles began{most}")
        progress = progress_printer(label, sched, num_sets * cfg.seeds, log)
        keep = functools.partial(partial.save, saved_at, label)  # a stopped run's states (with evaluate_stopped=0 any run's), before its evaluation
        evaluating = evaluation_printer(label, sched, num_sets * cfg.seeds, log)
        results, run = run_variant(fn, prog, sched, num_sets, cfg.seeds, budget, progress, saved, keep, evaluating, bool(cfg.evaluate_stopped))
        if run.metrics is None:
            log(
                f"{label}: stopped by its training budget ({budget:.3g} s) after {run.evals_done} of {sched.num_evals} "
                f"evaluations, kept in {saved_at} for the next command, not evaluated (evaluate_stopped=0)"
            )
            continue
        evaluated.append((num_sets * cfg.seeds, run.eval_seconds))
        compile_seconds = fn.ready_at() - compiling_since
        log(f"{label}: its init, chunk and evaluate had compiled {compile_seconds:.1f} s after the compiles began")
        for (name, g), result in zip(runs, results if uses_demos else results * len(runs)):
            result = dict(
                result, variant=name, study=cfg.study, env=cfg.env, algo=cfg.algo, seeds=list(range(cfg.seeds)),
                compile_seconds=compile_seconds, programs_compiled_together=len(plans), variants_in_program=in_program,
                overrides=variants[name].overrides, noise_ratio=g.noise_ratio, device=jax.devices()[0].device_kind,
                git=git_revision(), **set_facts[g.name],
            )
            write_atomic(g.dir / f"{name}.json", json.dumps(result))
            final = np.asarray(result["eval_return"])[:, -1]
            stopped = (
                f"; stopped by its training budget ({budget:.3g} s) after {result['evals_done']} of {result['num_evals']} evaluations"
                if result["stopped_early"] else ""
            )
            log(
                f"{g.name}/{name}: {cfg.seeds} seeds in {result['seconds']:.1f} s (compile excluded; "
                f"{result['sets_in_program']} set(s) of {', '.join(in_program)} in the program{stopped}), "
                f"{result['sps']:,.0f} SPS, final eval {final.mean():.1f} ± {final.std():.1f}"
            )
        if run.evals_done == sched.num_evals:  # removed once every curve it continued is written
            partial.remove(saved_at)
    return [g.dir for g in groups]

