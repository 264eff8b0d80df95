"""Data parallelism over the local devices: the env batch is sharded, everything else replicated.

A 1-D `Mesh` of axis `data` over the first `n` local devices; in a `TrainState`, every leaf of
`env_state` (leading axis = num_envs) gets `NamedSharding(mesh, P('data'))`, params, optimizer
state, normaliser, key and counter `NamedSharding(mesh, P())`; the demo instances, an argument
of their own, are replicated too. The jitted iteration is the same
program as on one device and GSPMD partitions it from those shardings, so results match one
device up to the order of float sums. What GSPMD does with it (checked in the compiled HLO on 2
CPU devices): each device steps its own envs, then the rollout is all-gathered once per
iteration (5 all-gathers, no all-reduce) and GAE, statistics and the whole update run
replicated on every device. So the simulator scales with devices and the update does not; a
`shard_map` update with per-device minibatches and `pmean`-ed gradients would, at the price of
results that differ from one device's.

Several processes (one per host, `distributed=true`): `initialize_distributed` connects them
before jax touches a device, the mesh then spans every process's devices, each process steps
its share of the envs, and the replicated metrics are read on each; only process 0 writes
files (`host_loop.run`), and checkpoints gather the envs from all processes (`checkpoint`).
Tested with 2 CPU processes on one machine (`tests/test_parallel.py`).
"""

from __future__ import annotations

import os
from typing import Any, Callable, Optional

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from lfnd_jax.config import ConfigError, first_line

AXIS = "data"


def initialize_distributed() -> str:
    """Connect this process to the others of a multi-process run (`jax.distributed.initialize`),
    once, before any jax computation; returns a sentence for the start-up line.

    On SLURM, Open MPI and the other clusters jax detects, nothing needs to be set. Elsewhere each
    process gets `JAX_COORDINATOR_ADDRESS` (host:port of process 0), `JAX_NUM_PROCESSES` and its
    `JAX_PROCESS_ID`. On CPU the processes' collectives run over gloo.
    """
    if not jax.distributed.is_initialized():
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
        counts = {name: os.environ.get(name) for name in ("JAX_NUM_PROCESSES", "JAX_PROCESS_ID")}
        try:
            counts = {name: None if v is None else int(v) for name, v in counts.items()}
            jax.distributed.initialize(num_processes=counts["JAX_NUM_PROCESSES"], process_id=counts["JAX_PROCESS_ID"])
        except Exception as err:  # ValueError (no cluster found, bad numbers), RuntimeError (too late, unreachable)
            raise ConfigError(
                "distributed=true could not connect the processes: set JAX_COORDINATOR_ADDRESS (host:port of "
                f"process 0), JAX_NUM_PROCESSES and JAX_PROCESS_ID, or launch on a cluster jax detects ({first_line(err)})"
            ) from None
    return f"process {jax.process_index()} of {jax.process_count()}, {jax.local_device_count()} local of {jax.device_count()} devices"


def resolve_num_devices(requested: Optional[int], num_envs: int, available: Optional[int] = None) -> tuple[int, str]:
    """How many devices to shard `num_envs` envs over, and a sentence saying why.

    `requested=None`: all devices if they divide num_envs, else 1. An explicit count must be at
    most the devices and divide num_envs (`ConfigError` otherwise). With several processes the
    mesh must hold every process's devices, so it is all of them or a `ConfigError`.
    """
    if jax.process_count() > 1:
        total = jax.device_count()
        if requested not in (None, total) or num_envs % total:
            raise ConfigError(
                f"a run of {jax.process_count()} processes shards size.num_envs={num_envs} over all {total} devices: "
                f"num_devices must be null or {total}, and {total} must divide size.num_envs"
            )
        return total, f"{total} devices of {jax.process_count()} processes"
    available = jax.local_device_count() if available is None else available
    if requested is None:
        if available > 1 and num_envs % available == 0:
            return available, f"num_devices=null -> {available} (all local devices)"
        if available > 1:
            return 1, f"num_devices=null -> 1 ({available} local devices do not divide num_envs={num_envs})"
        return 1, "num_devices=null -> 1 (one local device)"
    if requested < 1:
        raise ConfigError(f"num_devices must be >= 1 or null, got {requested}")
    if requested > available:
        raise ConfigError(f"num_devices={requested} but only {available} local device(s) are visible ({jax.default_backend()})")
    if num_envs % requested:
        raise ConfigError(f"num_devices={requested} must divide size.num_envs={num_envs} (each device steps num_envs / num_devices envs)")
    return requested, f"num_devices={requested}"


def make_mesh(num_devices: int) -> Mesh:
    """A 1-D mesh of axis `data` over the first `num_devices` devices (all processes' devices)."""
    return Mesh(np.array(jax.devices()[:num_devices]), (AXIS,))


def state_shardings(state: Any, mesh: Mesh) -> Any:
    """Shardings for a `TrainState` (concrete or abstract): `env_state` split on its leading axis."""
    replicated = NamedSharding(mesh, PartitionSpec())
    batch = NamedSharding(mesh, PartitionSpec(AXIS))
    shardings = jax.tree.map(lambda _: replicated, state)
    return shardings.replace(env_state=jax.tree.map(lambda _: batch, state.env_state))


def _replicated(shardings: Any) -> NamedSharding:
    return NamedSharding(jax.tree.leaves(shardings)[0].mesh, PartitionSpec())


def jit_step(fn: Callable, shardings: Optional[Any], num_args: int = 1) -> Any:
    """`jax.jit(fn, donate_argnums=0)` for `fn(state, *rest) -> (state, metrics)` with
    `num_args` arguments in all; with `shardings`, the state keeps them, the other arguments
    (the demo instances) are replicated and the metrics come back replicated."""
    if shardings is None:
        return jax.jit(fn, donate_argnums=0)
    replicated = _replicated(shardings)
    return jax.jit(fn, donate_argnums=0, in_shardings=(shardings,) + (replicated,) * (num_args - 1), out_shardings=(shardings, replicated))


def replicate(tree: Any, shardings: Optional[Any]) -> Any:
    """`tree` (e.g. the demo instances; None passes through) copied onto every device of `shardings`' mesh."""
    return tree if shardings is None else jax.device_put(tree, _replicated(shardings))


def place(init: Callable, key: jax.Array, demos: Any, state: Optional[Any], shardings: Optional[Any]) -> Any:
    """A fresh `init(key, demos)` laid out by `shardings`, or a restored `state` (NumPy arrays,
    whole on every process) moved onto them: each process copies in the slices its devices hold."""
    if state is None:
        return jax.jit(init)(key, demos) if shardings is None else jax.jit(init, out_shardings=shardings)(key, demos)
    if shardings is None:
        return jax.device_put(state)
    return jax.tree.map(lambda x, s: jax.make_array_from_callback(np.shape(x), s, lambda index: np.asarray(x)[index]), state, shardings)
