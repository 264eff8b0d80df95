"""Checkpoints of a run with orbax-checkpoint: the whole train state and the host loop's records.

A checkpoint `RUN_DIR/checkpoints/<iteration>/` holds two items: `state`, every leaf of the
`TrainState` pytree (all parameters, optimiser states, the observation normaliser, the batched
env state, the PRNG key and the iteration counter — generic over the pytree, so new fields are
saved too), and `host`, a JSON document with what the host loop has accumulated (metric rows,
evaluations, timers) so a resumed run continues `metrics.csv` and `summary.json`. Orbax writes
each checkpoint to a temporary directory and renames it when complete, so a killed process
leaves the previous checkpoints intact; only the latest `keep` are kept.

A run of several processes (`distributed=true`) checkpoints too: every process calls `save`
and `restore` alike, the env shards are gathered so each process holds the whole state, and
orbax writes it once, from process 0, into a run directory all processes must share.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import jax
import numpy as np
import orbax.checkpoint as ocp
from jax.experimental import multihost_utils

from lfnd_jax.config import ConfigError, first_line

STATE, HOST = "state", "host"


def directory(run_dir: Path) -> Path:
    """Where a run's checkpoints live."""
    return Path(run_dir).absolute() / "checkpoints"


def manager(run_dir: Path, keep: int = 2, create: bool = True) -> ocp.CheckpointManager:
    """An orbax `CheckpointManager` over `RUN_DIR/checkpoints` keeping the latest `keep`."""
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=create, cleanup_tmp_directories=True)
    return ocp.CheckpointManager(directory(run_dir), options=options, item_names=(STATE, HOST))


def _to_host(state: Any) -> Any:
    """Copy every leaf to a NumPy array (the next chunk donates the device buffers), gathered
    from all processes in a multi-process run (a collective: every process must call it); orbax
    cannot store zero-size arrays (e.g. MJX's empty contact fields), so those become `None`."""
    if jax.process_count() > 1:
        state = multihost_utils.process_allgather(state, tiled=True)
    return jax.tree.map(lambda x: np.array(x) if np.size(x) else None, state)


def save(mngr: ocp.CheckpointManager, step: int, state: Any, host: dict) -> None:
    """Start writing checkpoint `step` (asynchronously; `mngr.wait_until_finished()` to block)."""
    args = ocp.args.Composite(**{STATE: ocp.args.StandardSave(_to_host(state)), HOST: ocp.args.JsonSave(host)})
    mngr.save(step, args=args)


def restore(mngr: ocp.CheckpointManager, step: int, like: Any) -> tuple[Any, dict]:
    """Checkpoint `step` as a pytree of NumPy arrays shaped like `like` (e.g.
    `jax.eval_shape(trainer.init, key)`; `parallel.place` puts it on the devices), and its host
    record. Raises `ConfigError` if the shapes disagree."""
    target = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype) if np.prod(x.shape) else None, like)
    args = ocp.args.Composite(**{STATE: ocp.args.StandardRestore(target), HOST: ocp.args.JsonRestore()})
    try:
        restored = mngr.restore(step, args=args)
    except Exception as err:  # orbax raises ValueError/KeyError/... on a structure or shape mismatch
        raise ConfigError(
            f"checkpoint {mngr.directory / str(step)} does not match this run's config ({type(err).__name__}: {first_line(err)})"
        ) from None
    fill = lambda x, saved: np.zeros(x.shape, x.dtype) if saved is None else saved
    state = jax.tree.map(fill, like, restored[STATE])
    for saved, ref in zip(jax.tree.leaves(state), jax.tree.leaves(like)):
        if np.shape(saved) != tuple(ref.shape) or np.asarray(saved).dtype != ref.dtype:
            raise ConfigError(
                f"checkpoint {mngr.directory / str(step)} does not match this run's config "
                f"(a leaf is {np.asarray(saved).dtype}{list(np.shape(saved))}, the run needs {ref.dtype}{list(ref.shape)})"
            )
    return state, restored[HOST]


def restore_raw(run_dir: Path, step: Optional[int] = None) -> tuple[int, dict]:
    """The `state` item of checkpoint `step` (default: the latest) as nested dicts of NumPy
    arrays keyed by field name (`["params"]["policy"]`, `["normalizer"]`, ...), no config needed."""
    mngr = manager(run_dir, create=False) if directory(run_dir).is_dir() else None
    steps = mngr.all_steps() if mngr is not None else []
    if not steps:
        raise ConfigError(f"no checkpoints in {directory(run_dir)}")
    step = max(steps) if step is None else step
    if step not in steps:
        raise ConfigError(f"no checkpoint {step} in {directory(run_dir)}; there are: {', '.join(map(str, sorted(steps)))}")
    return step, mngr.restore(step, args=ocp.args.Composite(**{STATE: ocp.args.StandardRestore()}))[STATE]
