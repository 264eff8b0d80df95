"""The host loop behind `python -m lfnd_jax.train` (the CLI itself is `lfnd_jax.train`).

The loop runs the two halves of `Trainer.chunk` — `iterations` and `evaluate`, each one XLA
program compiled once, the demo instances an argument of `iterations` — `num_evals` times, so
the same key gives the same run as `train_fn`.
SPS counts training time only (like brax's `training/sps`); evaluation is timed apart. Between
chunks it prints a progress line and writes the run directory:
`config.yaml` (resolved), `metrics.csv` (one row per iteration), `final_params.msgpack`,
`final_policy.msgpack` (a policy file, `lfnd_jax.policy_io`),
`summary.json` (schedule, timings, eval curve, device, git revision) and `learning_curve.png`.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Callable, Optional

import jax
import numpy as np
from brax.envs.base import Env
from flax import serialization
from jax.experimental import multihost_utils
from omegaconf import OmegaConf

from lfnd_jax import checkpoint, guard, parallel, program_cache
from lfnd_jax import config as config_lib
from lfnd_jax.demos import Demonstrations, load_demos
from lfnd_jax.envs import make_env
from lfnd_jax.files import save_figure, write_atomic
from lfnd_jax.policy_io import save_policy
from lfnd_jax.provenance import git_revision
from lfnd_jax.trainer import Trainer, TrainState, make_trainer


def _fmt_duration(seconds: float) -> str:
    seconds = int(max(seconds, 0))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def mean_train_return(m_iter: dict) -> Optional[float]:
    """The mean return of the training episodes that ended in these iterations (None if none did:
    long episodes that never terminate, e.g. humanoidstandup's, often end in no chunk)."""
    returns = m_iter["train_episode_return"]
    finished = returns[np.isfinite(returns)]
    return float(finished.mean()) if finished.size else None


def train_return_text(m_iter: dict) -> str:
    """`mean_train_return` for a progress line; IL (no rollout, so no critic loss) shows its demo
    NLL after the last iteration instead, averaged over the runs (leading axes) as the return is."""
    if "loss_value" not in m_iter:
        return f"no rollout (IL), demo NLL {float(np.asarray(m_iter['loss_demo'])[..., -1].mean()):.3f}"
    mean = mean_train_return(m_iter)
    return f"train return {mean:.1f}" if mean is not None else "no training episode ended"


def progress_line(trainer: Trainer, eval_index: int, env_steps: int, sps: float, eta: float, m_iter: dict, m_eval: dict) -> str:
    """One line per evaluation: steps, SPS, eval return, training return, demo weights, ETA."""
    parts = [
        f"[eval {eval_index + 1}/{trainer.schedule.num_evals}]",
        f"steps {env_steps:,}",
        f"{sps:,.0f} SPS",
        f"eval return {m_eval['eval_return']:.1f} ± {m_eval['eval_return_std']:.1f}",
        train_return_text(m_iter),
    ]
    if "demo_weight_mean" in m_iter:
        parts.append(
            f"w mean {m_iter['demo_weight_mean'][-1]:.3f}, w>0 {m_iter['demo_weight_pos_frac'][-1]:.2f}"
            + (f", AUROC {m_iter['demo_auroc'][-1]:.2f}" if np.isfinite(m_iter["demo_auroc"][-1]) else "")
        )
    parts.append(f"ETA {_fmt_duration(eta)}")
    return " | ".join(parts)


def plot_curve(path: Path, steps: np.ndarray, returns: np.ndarray, stds: np.ndarray, title: str, demos: Optional[Demonstrations]) -> None:
    """Eval return vs env steps, with the demos' clean / noisy average returns as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(steps, returns, marker="o", label="eval return")
    ax.fill_between(steps, returns - stds, returns + stds, alpha=0.2)
    if demos is not None:
        ret = demos.returns()
        noisy = np.zeros(len(ret), bool) if demos.noisy is None else demos.noisy
        if (~noisy).any():
            ax.axhline(ret[~noisy].mean(), color="g", ls="--", label="clean demos (mean)")
        if noisy.any():
            ax.axhline(ret[noisy].mean(), color="r", ls=":", label="noisy demos (mean)")
    ax.set_xlabel("env steps")
    ax.set_ylabel("return")
    ax.set_title(title)
    ax.legend(loc="best")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def resolve_demos(cfg: config_lib.TrainConfig, env) -> Optional[Demonstrations]:
    """The demo set a method needs: `cfg.demos` (name or path), else the env's shipped set."""
    if cfg.method.name not in config_lib.DEMO_METHODS:
        return None
    episode_length = cfg.size.episode_length or cfg.env.episode_length
    return load_demos(cfg.demos or cfg.env.name, env.observation_size, env.action_size, episode_length)


def run_identity(cfg: config_lib.TrainConfig, env: Env) -> dict:
    """The head of a run's `summary.json` (training's and the expert runs'): what was trained, on
    what and by which code; `policy_meta` copies it into policy files."""
    return dict(
        env=cfg.env.name,
        backend=cfg.env.backend,
        obs_size=env.observation_size,
        action_size=env.action_size,
        policy_scale=cfg.algo.policy_scale,
        method=cfg.method.name,
        algo=cfg.algo.name,
        seed=cfg.seed,
        device=jax.devices()[0].device_kind,
        git=git_revision(),
    )


def policy_meta(summary: dict, **extra) -> dict:
    """What a policy file needs to rebuild its network (from a run's summary), plus provenance."""
    keys = ("env", "backend", "obs_size", "action_size", "policy_scale", "method", "algo", "seed", "device", "git")
    return dict(hidden_sizes=list(summary["schedule"]["policy_hidden_sizes"]), **{k: summary[k] for k in keys}, **extra)


class NonFiniteError(RuntimeError):
    """Training produced a non-finite loss, gradient or parameter; the message says which, when,
    and which checkpoint is the last good one."""


def _chunk_rows(sched: config_lib.Schedule, e: int, m_iter: dict, m_eval: Optional[dict], upto: Optional[int] = None) -> list[dict]:
    """metrics.csv rows of chunk `e` (eval columns filled on its last row); the first `upto`."""
    rows = []
    for i in range(sched.iters_per_eval if upto is None else upto):
        it = e * sched.iters_per_eval + i + 1
        row = {"iteration": it, "env_steps": it * sched.env_steps_per_iter}
        row.update({k: float(v[i]) for k, v in m_iter.items()})
        if m_eval is not None:
            last = i == sched.iters_per_eval - 1
            row.update({k: float(v) if last else "" for k, v in m_eval.items()})
        rows.append(row)
    return rows


def _tensorboard(run_dir: Path, purge_step: Optional[int]):
    """A TensorBoard writer on RUN_DIR/tb; `purge_step` hides events a resumed run rewrites."""
    from tensorboardX import SummaryWriter

    return SummaryWriter(str(run_dir / "tb"), purge_step=purge_step, flush_secs=30)


def _log_scalars(writer: Any, rows: list[dict], evaluation: Optional[dict]) -> None:
    """Each row's finite metrics (`train/...`, `eval/...`) and the chunk's timing at its env
    steps. A NaN is left to metrics.csv: `train_episode_return` is NaN in an iteration where no
    episode ended, and a non-finite loss stops the run with its own error."""
    for row in rows:
        for k, v in row.items():
            if k not in ("iteration", "env_steps") and v != "" and np.isfinite(v):
                writer.add_scalar(f"{'eval' if k.startswith('eval_') else 'train'}/{k}", v, row["env_steps"])
    if evaluation is not None:
        for k in ("sps", "train_time"):
            writer.add_scalar(f"time/{k}", evaluation[k], evaluation["env_steps"])
    writer.flush()


def run(
    cfg: Any,
    run_dir: Optional[Path] = None,
    log=print,
    on_eval: Optional[Callable[[int, TrainState, dict], None]] = None,
    resume: bool = False,
    env_wrapper: Optional[Callable[[Env], Env]] = None,
    stored_programs: bool = False,
) -> tuple[TrainState, dict]:
    """Train with progress output; write the run directory if `run_dir` is given.

    `on_eval(eval_index, state, eval_metrics)` runs on the host after each evaluation (e.g. to
    keep policy snapshots); `state` is only valid during the call. With a `run_dir`, the whole
    train state and the loop's records are checkpointed every `cfg.checkpoint_every` chunks;
    `resume=True` continues the run in `run_dir` from its latest checkpoint, giving the metrics
    an uninterrupted run gives. `env_wrapper(env) -> env` wraps the env before training (a hook
    for tests, e.g. fault injection). Raises `NonFiniteError` when the guard trips; the
    poisoned state is not checkpointed. `stored_programs=True` (the CLI's default) keeps the
    traced programs beside JAX's persistent compilation cache and reuses them
    (`program_cache`): on one device, without `env_wrapper`, with that cache on.

    With `cfg.distributed`, every process calls `run` alike (`parallel.initialize_distributed`
    connects them first) with the same `run_dir`, on a filesystem they all share: process 0 logs
    and writes the run's files; the checkpoints are of the whole run (every process's envs), and
    every process saves and restores them (`checkpoint`).
    """
    cfg = config_lib.to_train_config(cfg)
    git_revision()  # the code the run starts with (`provenance.git_revision` keeps the first answer)
    processes_note = parallel.initialize_distributed() if cfg.distributed else None
    cfg, size_note = config_lib.resolve_size(cfg)
    config_lib.schedule(cfg)  # validate before anything is built or compiled
    primary = jax.process_index() == 0
    files_dir = run_dir if primary else None  # process 0 writes the files; the checkpoints are everyone's
    if not primary:
        log = lambda line: None
    if run_dir is not None and not resume and checkpoint.directory(run_dir).is_dir() and any(checkpoint.directory(run_dir).iterdir()):
        raise config_lib.ConfigError(
            f"{run_dir} already holds checkpoints: continue that run with resume={run_dir}, or pick another run_dir"
        )
    env = make_env(cfg.env.name, cfg.env.backend)
    if env_wrapper is not None:
        env = env_wrapper(env)
    demos = resolve_demos(cfg, env)
    trainer = make_trainer(cfg, env, demos)
    sched = trainer.schedule
    num_devices, devices_note = parallel.resolve_num_devices(cfg.num_devices, sched.num_envs)
    key = jax.random.key(cfg.seed)
    shardings = programs = None
    if stored_programs and env_wrapper is None and num_devices == 1 and not cfg.distributed:
        programs = program_cache.for_config(cfg)
    if num_devices > 1:
        shardings = parallel.state_shardings(jax.eval_shape(trainer.init, key, trainer.demos), parallel.make_mesh(num_devices))
    log(
        f"lfnd_jax: env={cfg.env.name} ({cfg.env.backend}) algo={cfg.algo.name} method={cfg.method.name} "
        f"seed={cfg.seed} | {size_note} | device {jax.devices()[0].device_kind}, {devices_note} | "
        + (f"{processes_note} | " if processes_note else "")
        + f"{sched.num_envs} envs, {sched.env_steps_per_iter:,} steps/iter, {sched.num_iterations} iterations, "
        f"{sched.num_evals} evals"
        + (f" | demos: {demos.num_trajectories} trajectories, {int(demos.lengths.sum())} instances" if demos else "")
    )
    t0 = time.time()
    progress = {"evals_done": 0, "rows": [], "evals": [], "train_time": 0.0, "eval_time": 0.0}
    state = mngr = writer = None
    if run_dir is not None:
        if primary:
            run_dir.mkdir(parents=True, exist_ok=True)
        if primary and not resume:
            write_atomic(run_dir / "config.yaml", OmegaConf.to_yaml(OmegaConf.structured(cfg)))
        if cfg.checkpoint_every or checkpoint.directory(run_dir).is_dir():
            mngr = checkpoint.manager(run_dir, cfg.keep_checkpoints)
        latest = None if mngr is None or not resume else mngr.latest_step()
        if jax.process_count() > 1:
            _check_shared(run_dir, latest)
        if latest is not None:
            shapes = programs.out_shapes("init", trainer.init, key, trainer.demos) if programs else jax.eval_shape(trainer.init, key, trainer.demos)
            state, progress = checkpoint.restore(mngr, latest, shapes)
            log(f"resumed from {checkpoint.directory(run_dir) / str(latest)} ({progress['evals_done']}/{sched.num_evals} evals done)")
        elif resume:
            log(f"no checkpoint in {checkpoint.directory(run_dir)} yet: starting {run_dir} from the beginning")
        first_step = (progress["evals_done"] * sched.iters_per_eval + 1) * sched.env_steps_per_iter
        writer = _tensorboard(run_dir, first_step if resume else None) if primary else None
    try:
        state, summary = _loop(cfg, trainer, env, files_dir, log, on_eval, state, progress, mngr, writer, key, t0, shardings, programs)
    finally:
        if mngr is not None:
            mngr.wait_until_finished()
            mngr.close()
        if writer is not None:
            writer.close()
    if files_dir is not None:
        write_atomic(run_dir / "summary.json", json.dumps(summary, indent=1))
        payload = {"params": state.params, "normalizer": state.normalizer}
        write_atomic(run_dir / "final_params.msgpack", serialization.to_bytes(jax.device_get(payload)))
        evals = summary["evals"]
        meta = policy_meta(summary, env_steps=summary["env_steps"], eval_return=evals[-1]["eval_return"])
        save_policy(run_dir / "final_policy.msgpack", state.params.policy, state.normalizer, meta)
        plot_curve(
            run_dir / "learning_curve.png",
            np.array([r["env_steps"] for r in evals]),
            np.array([r["eval_return"] for r in evals]),
            np.array([r["eval_return_std"] for r in evals]),
            f"{cfg.env.name} · {cfg.method.name} · {cfg.algo.name} · seed {cfg.seed}",
            demos,
        )
        log(f"run directory: {run_dir}")
    return state, {**summary, "rows": progress["rows"]}


def _check_shared(run_dir: Path, latest: Optional[int]) -> None:
    """`ConfigError` unless every process of the run found the same latest checkpoint (a
    collective): one that did not is looking at another copy of `run_dir`, not a shared one."""
    seen = multihost_utils.process_allgather(np.int32(-1 if latest is None else latest)).tolist()
    if len(set(seen)) > 1:
        found = ", ".join(f"process {i}: {'none' if step < 0 else step}" for i, step in enumerate(seen))
        raise config_lib.ConfigError(
            f"the processes see different checkpoints in {checkpoint.directory(run_dir)} ({found}): "
            "run_dir must be on a filesystem every process shares"
        )


class Pending:
    """A function compiling in the background (`job` run on `pool`; `compile_loop`,
    `experiments.programs.compile_all`): calling it, or reading its `out_info`, waits for its
    compile (and raises the compile's error, if any)."""

    def __init__(self, pool: ThreadPoolExecutor, job: Callable[[], Any]) -> None:
        self.ready_at: Optional[float] = None  # time.time() when the compile ended

        def run():
            compiled = job()
            self.ready_at = time.time()
            return compiled

        self.future = pool.submit(run)

    def __call__(self, *args):
        return self.future.result()(*args)

    @property
    def out_info(self):
        return self.future.result().out_info

    def wait(self) -> float:
        """`ready_at`, once the compile has ended."""
        self.future.result()
        return self.ready_at


def wait_for(*fns: Callable) -> float:
    """Seconds spent waiting for those of `fns` that are still compiling (`Pending`)."""
    t = time.time()
    for fn in fns:
        if isinstance(fn, Pending):
            fn.wait()
    return time.time() - t


def compile_loop(
    trainer: Trainer,
    key: jax.Array,
    state: Optional[TrainState],
    shardings: Optional[Any] = None,
    programs: Optional[program_cache.ProgramCache] = None,
) -> tuple[TrainState, Any, Any]:
    """(state, iterations, evaluate): the loop's two programs AOT-compiled for the state's shapes,
    and `init(key, demos)` run when no (restored) `state` is given. `iterations(state)` passes
    the trainer's demo instances (`Trainer.demos`) as the program's argument. The three compile
    concurrently, from abstract shapes (XLA compiles in parallel threads), and this returns once
    `init` has run and `iterations` has compiled: `evaluate` is first needed after a chunk of
    iterations, so it goes on compiling beside them and its first call waits for it (for
    walker2d's MJX programs it is the larger of the two: a reset and a step against a step).
    With `programs` (one device only), the three come from stored exports instead of being
    traced (`program_cache`)."""
    demos = parallel.replicate(trainer.demos, shardings)
    if programs is None:
        abstract = jax.eval_shape(trainer.init, key, demos) if state is None else _shapes(state)
        compile_iterations = lambda: parallel.jit_step(trainer.iterations, shardings, 2).lower(abstract, demos).compile()
        compile_evaluate = lambda: parallel.jit_step(trainer.evaluate, shardings).lower(abstract).compile()
        start = lambda: parallel.place(trainer.init, key, demos, state, shardings)
    else:
        if shardings is not None:
            raise ValueError("stored programs are for one device; pass programs=None with shardings")
        abstract = programs.out_shapes("init", trainer.init, key, demos) if state is None else _shapes(state)
        compile_iterations = lambda: programs.compile("iterations", trainer.iterations, abstract, demos, donate_first=True)
        compile_evaluate = lambda: programs.compile("evaluate", trainer.evaluate, abstract, donate_first=True)
        start = lambda: programs.compile("init", trainer.init, key, demos)(key, demos) if state is None else jax.device_put(state)
    pool = ThreadPoolExecutor(2)
    compiled_iterations, evaluate = Pending(pool, compile_iterations), Pending(pool, compile_evaluate)
    pool.shutdown(wait=False)  # the compiles go on; the threads end with them
    state = start()
    wait_for(compiled_iterations)

    def iterations(state: TrainState) -> tuple[TrainState, dict]:
        return compiled_iterations(state, demos)

    return state, iterations, evaluate


def _shapes(tree: Any) -> Any:
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), tree)


def _loop(
    cfg: config_lib.TrainConfig,
    trainer: Trainer,
    env: Env,
    run_dir: Optional[Path],
    log: Callable[[str], None],
    on_eval: Optional[Callable[[int, TrainState, dict], None]],
    state: Optional[TrainState],
    progress: dict,
    mngr: Optional[checkpoint.ocp.CheckpointManager],
    writer: Any,
    key: jax.Array,
    t0: float,
    shardings: Optional[Any] = None,
    programs: Optional[program_cache.ProgramCache] = None,
) -> tuple[TrainState, dict]:
    """The chunks of `run` from `progress['evals_done']` on; returns the final state and summary.

    `shardings` (from `parallel.state_shardings`) lays the state out over several devices;
    `programs` supplies stored programs (`compile_loop`)."""
    sched = trainer.schedule
    state, iterations, evaluate = compile_loop(trainer, key, state, shardings, programs)
    log(f"compiled in {time.time() - t0:.1f} s" + (f" ({programs.describe()})" if programs is not None else ""))

    rows, evals = progress["rows"], progress["evals"]
    if run_dir is not None and rows:
        _write_csv(run_dir / "metrics.csv", rows)  # drop rows of chunks after the checkpoint
    for e in range(progress["evals_done"], sched.num_evals):
        t = time.time()
        state, m_iter = iterations(state)
        m_iter = jax.device_get(m_iter)
        dt = time.time() - t
        bad = np.flatnonzero(m_iter[guard.METRIC])
        if bad.size:
            rows.extend(_chunk_rows(sched, e, m_iter, None, upto=int(bad[0]) + 1))
            if run_dir is not None:
                _write_csv(run_dir / "metrics.csv", rows)
                _log_scalars(writer, rows[-int(bad[0]) - 1 :], None)
            if mngr is not None:
                mngr.wait_until_finished()
            last = None if mngr is None or mngr.latest_step() is None else mngr.directory / str(mngr.latest_step())
            what = guard.describe(m_iter[guard.METRIC][bad[0]], m_iter)
            raise NonFiniteError(
                f"non-finite {what} at iteration {e * sched.iters_per_eval + int(bad[0]) + 1}; "
                f"last good checkpoint: {last or 'none'}"
            )
        wait_for(evaluate)  # the first time, for the rest of its compile (not evaluation time)
        t = time.time()
        state, m_eval = evaluate(state)
        m_eval = jax.device_get(m_eval)
        progress["eval_time"] += time.time() - t
        progress["train_time"] += dt
        train_time, eval_time = progress["train_time"], progress["eval_time"]
        env_steps = (e + 1) * sched.iters_per_eval * sched.env_steps_per_iter
        sps = sched.iters_per_eval * sched.env_steps_per_iter / dt
        eta = (train_time + eval_time) / (e + 1) * (sched.num_evals - e - 1)
        log(progress_line(trainer, e, env_steps, sps, eta, m_iter, m_eval))
        chunk_rows = _chunk_rows(sched, e, m_iter, m_eval)
        rows.extend(chunk_rows)
        evals.append({"env_steps": env_steps, "sps": sps, "train_time": train_time, **{k: float(v) for k, v in m_eval.items()}})
        progress["evals_done"] = e + 1
        if run_dir is not None:
            _write_csv(run_dir / "metrics.csv", rows)
            _log_scalars(writer, chunk_rows, evals[-1])
        if mngr is not None and cfg.checkpoint_every and ((e + 1) % cfg.checkpoint_every == 0 or e + 1 == sched.num_evals):
            checkpoint.save(mngr, (e + 1) * sched.iters_per_eval, state, progress)
        if on_eval is not None:
            on_eval(e, state, evals[-1])

    total_steps = sched.num_iterations * sched.env_steps_per_iter
    train_time, eval_time = progress["train_time"], progress["eval_time"]
    log(
        f"done: {total_steps:,} env steps, {train_time:.1f} s training ({total_steps / train_time:,.0f} SPS), "
        f"{eval_time:.1f} s evaluating, {time.time() - t0:.1f} s in all"
    )
    summary = {
        **run_identity(cfg, env),
        "num_devices": 1 if shardings is None else len(jax.tree.leaves(shardings)[0].mesh.devices.flat),
        "schedule": dataclasses.asdict(sched),
        "env_steps": total_steps,
        "train_seconds": train_time,
        "eval_seconds": eval_time,
        "train_sps": total_steps / train_time,
        "evals": evals,
    }
    return state, summary


def _write_csv(path: Path, rows: list[dict]) -> None:
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=list(rows[0].keys()))
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(path, text.getvalue())
