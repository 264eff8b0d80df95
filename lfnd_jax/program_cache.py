"""Traced and lowered programs kept on disk (`jax.export`), so that a warm start skips tracing.

JAX's persistent compilation cache skips XLA's compile, not the Python tracing and lowering
before it: for walker2d (MJX) on one H100 that was 15 s of a 29 s start with the cache warm
(`benchmarks/RESULTS.md`), the MJX step being traced inside every program. A `ProgramCache`
keeps each program's `jax.export` serialization (StableHLO plus its calling convention) and
compiles that instead: a hit costs a file read and an XLA compile, itself a persistent-cache hit
when that cache is warm. A miss exports (one trace and lowering, as `jit` does), stores the
file and compiles the same module, so the next start hits both caches.

A stored program is found by its `identity` (what built it: the config, this package's source,
the library versions and the device) with the program's name and its arguments' tree, shapes
and dtypes. Nothing else may change the program: `host_loop.run` uses the cache only for an
env that `make_env` built (no `env_wrapper`) on one device, and demonstrations are arguments,
never constants (`trainer.Trainer`). Reading a file that fails for any reason exports afresh;
the cache never changes a result, only the time to the first one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import pickle
import warnings
from pathlib import Path
from typing import Any, Callable, Optional

import jax
from jax import export

from lfnd_jax.files import write_atomic

_PACKAGE_DIR = Path(__file__).resolve().parent
_LIBRARIES = ("jax", "jaxlib", "brax", "mujoco", "mujoco-mjx", "flax", "optax")
SUBDIR = "lfnd_programs"  # under JAX's persistent compilation cache directory


def _version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "none"


def environment_identity() -> str:
    """What every program depends on besides its config: this package's source, the library
    versions, the jax settings that change tracing, and the device."""
    h = hashlib.sha256()
    for path in sorted(_PACKAGE_DIR.rglob("*.py")):
        h.update(path.relative_to(_PACKAGE_DIR).as_posix().encode())
        h.update(path.read_bytes())
    device = jax.devices()[0]
    h.update(repr([(name, _version(name)) for name in _LIBRARIES]).encode())
    h.update(repr((device.platform, device.device_kind, jax.device_count(), jax.config.jax_enable_x64,
                   jax.config.jax_default_matmul_precision)).encode())
    return h.hexdigest()


@dataclasses.dataclass(frozen=True)
class ProgramCache:
    """Stored programs under `directory`, for programs built from `identity`."""

    directory: Path
    identity: str
    read: set = dataclasses.field(default_factory=set, compare=False)  # names of the programs found stored
    traced: set = dataclasses.field(default_factory=set, compare=False)  # names of those exported (traced) here

    def describe(self) -> str:
        """Where this start's programs came from, for the run's log."""
        read, traced = ", ".join(sorted(self.read - self.traced)), ", ".join(sorted(self.traced))
        parts = ([f"read {read}"] if read else []) + ([f"traced and stored {traced}"] if traced else [])
        return f"stored programs in {self.directory}: {'; '.join(parts) or 'none'}"

    def _path(self, name: str, in_tree: Any, avals: list) -> Optional[Path]:
        """The file for this program; None when its argument tree cannot be pickled (then it is
        not cached). The tree's pickle, not its text: static fields print as object addresses
        (MJX's contact arrays), which differ between processes."""
        try:
            tree_bytes = pickle.dumps(in_tree)
        except Exception:
            return None
        h = hashlib.sha256(self.identity.encode())
        h.update(tree_bytes)
        h.update(repr((name, [(a.shape, str(a.dtype)) for a in avals])).encode())
        return self.directory / f"{name}-{h.hexdigest()[:32]}.jaxexport"

    def _load(self, path: Optional[Path]) -> Optional[tuple[export.Exported, Any]]:
        if path is None or not path.is_file():
            return None
        try:
            stored = pickle.loads(path.read_bytes())
            return export.deserialize(bytearray(stored["exported"])), stored["out_tree"]
        except Exception as err:  # a truncated or foreign file: export afresh, never fail the run
            warnings.warn(f"ignoring the stored program {path} ({type(err).__name__}: {err}); exporting it again", stacklevel=3)
            return None

    def _store(self, path: Optional[Path], exported: export.Exported, out_tree: Any) -> None:
        if path is None:
            return
        try:
            payload = pickle.dumps({"exported": bytes(exported.serialize()), "out_tree": out_tree})
            write_atomic(path, payload)
        except Exception as err:  # a read-only cache, an unpicklable result tree: the run goes on uncached
            warnings.warn(f"could not store the program {path} ({type(err).__name__}: {err})", stacklevel=3)

    def exported(self, name: str, fn: Callable, *args: Any) -> tuple[export.Exported, Any]:
        """`fn(*args)` as a stored `Exported` of its flattened form, and its output tree; exported
        and stored first when not found. `args` may be arrays or `jax.ShapeDtypeStruct`s."""
        leaves, in_tree = jax.tree.flatten(args)
        avals = [jax.ShapeDtypeStruct(x.shape, x.dtype) for x in leaves]
        path = self._path(name, in_tree, avals)
        found = self._load(path)
        if found is not None:
            self.read.add(name)
            return found
        out_tree = {}

        def flat(*flat_args):
            out = fn(*jax.tree.unflatten(in_tree, flat_args))
            out_leaves, out_tree["tree"] = jax.tree.flatten(out)
            return out_leaves

        exported = export.export(jax.jit(flat))(*avals)
        self.traced.add(name)
        self._store(path, exported, out_tree["tree"])
        return exported, _as_loaded(out_tree["tree"])

    def _exported_or_none(self, name: str, fn: Callable, *args: Any) -> Optional[tuple[export.Exported, Any]]:
        """`exported(...)`, or None with a warning when `fn` cannot be exported (e.g. a custom
        call that `jax.export` does not know to be stable): the caller then traces it as `jit` does."""
        try:
            return self.exported(name, fn, *args)
        except Exception as err:
            warnings.warn(f"program {name!r} could not be exported ({type(err).__name__}: {err}); tracing it instead", stacklevel=3)
            return None

    def out_shapes(self, name: str, fn: Callable, *args: Any) -> Any:
        """`jax.eval_shape(fn, *args)`, from the stored program when there is one."""
        found = self._exported_or_none(name, fn, *args)
        if found is None:
            return jax.eval_shape(fn, *args)
        exported, out_tree = found
        return jax.tree.unflatten(out_tree, [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in exported.out_avals])

    def compile(self, name: str, fn: Callable, *args: Any, donate_first: bool = False) -> Callable:
        """`jax.jit(fn, donate_argnums=0 if donate_first else ()).lower(*args).compile()`, from
        the stored program: a callable with `fn`'s arguments and result."""
        found = self._exported_or_none(name, fn, *args)
        if found is None:
            return jax.jit(fn, donate_argnums=0 if donate_first else ()).lower(*args).compile()
        exported, out_tree = found
        in_tree = jax.tree.structure(args)
        donate = tuple(range(len(jax.tree.leaves(args[0])))) if donate_first else ()
        compiled = jax.jit(_named(exported.call, name), donate_argnums=donate).lower(*exported.in_avals).compile()

        def call(*call_args: Any) -> Any:
            leaves, tree = jax.tree.flatten(call_args)
            if tree != in_tree:
                raise ValueError(f"program {name!r} was compiled for arguments {in_tree}, got {tree}")
            return jax.tree.unflatten(out_tree, compiled(*leaves))

        return call


def _named(fn: Callable, name: str) -> Callable:
    """`fn` under `name`, which `jit` gives its program (`jit_<name>` in XLA's dumps and in the
    persistent compilation cache's file names), rather than `Exported.call`'s `call`."""

    def program(*args: Any) -> Any:
        return fn(*args)

    program.__name__ = program.__qualname__ = name
    return program


def _as_loaded(tree: Any) -> Any:
    """`tree` as a later process loads it: a pickled tree's pickle can differ from the original's
    (MJX's static arrays), and the programs that take this output as their argument are found by
    that pickle, so the run that exports must look them up as the next one will."""
    try:
        return pickle.loads(pickle.dumps(tree))
    except Exception:
        return tree


def for_config(cfg: Any) -> Optional[ProgramCache]:
    """The cache for programs built from `cfg` (a `TrainConfig`), under JAX's persistent
    compilation cache directory; None when that cache is off. The seed, the demonstration set and
    the run directory are left out of the identity: the seed is the key argument, the set is an
    argument too (its shapes are in each program's file name), the directory is in no program."""
    cache_dir = jax.config.jax_compilation_cache_dir
    if not cache_dir or not jax.config.jax_enable_compilation_cache:
        return None
    program_cfg = dataclasses.replace(cfg, seed=0, demos=None, run_dir=None)
    identity = hashlib.sha256((environment_identity() + repr(program_cfg)).encode()).hexdigest()
    return ProgramCache(Path(cache_dir) / SUBDIR, identity)
