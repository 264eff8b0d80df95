"""The non-finite guard: one int32 metric per iteration naming the first non-finite quantity.

Computed on device inside the iteration (no host sync); the host loop reads it with the other
metrics after each chunk and stops the run before checkpointing a poisoned state. Gradients
are checked through the optimiser's state: Adam's moments are running sums of the gradients,
so a non-finite gradient makes them non-finite.
"""

from __future__ import annotations

from typing import Any, Iterable

import jax
import jax.numpy as jnp

METRIC = "nonfinite"  # 0: all finite; i > 0: quantities(...)[i - 1] is the first non-finite one
TREES = ("gradients (optimiser state)", "params", "normalizer")


def quantities(metric_names: Iterable[str]) -> tuple[str, ...]:
    """What the guard checks, in order: `loss_total`, the other `loss_*` metrics, then `TREES`."""
    losses = sorted(k for k in metric_names if k.startswith("loss_"))
    losses.sort(key=lambda k: k != "loss_total")
    return tuple(losses) + TREES


def _finite(tree: Any) -> jax.Array:
    leaves = [jnp.isfinite(x).all() for x in jax.tree.leaves(tree) if jnp.issubdtype(x.dtype, jnp.inexact)]
    return jnp.stack(leaves).all() if leaves else jnp.asarray(True)


def first_nonfinite(metrics: dict, opt_state: Any, params: Any, normalizer: Any) -> jax.Array:
    """The guard metric: 1 + index into `quantities(metrics)` of the first non-finite one, or 0."""
    names = quantities(metrics)
    finite = [_finite(metrics[k]) for k in names[: -len(TREES)]] + [_finite(t) for t in (opt_state, params, normalizer)]
    bad = ~jnp.stack(finite)
    return jnp.where(bad.any(), jnp.argmax(bad) + 1, 0).astype(jnp.int32)


def describe(code: int, metric_names: Iterable[str]) -> str:
    """The name of the quantity a non-zero guard code points at."""
    return quantities(metric_names)[int(code) - 1]
