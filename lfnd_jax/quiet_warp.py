"""Keep mujoco-mjx's optional-backend notice off stdout.

`import mujoco.mjx` (which every brax import does) runs `mujoco/mjx/warp/__init__.py`, which
prints `Failed to import warp: ...` and `Failed to import mujoco_warp: ...` to stdout whenever
NVIDIA Warp is not installed. lfnd_jax never uses the Warp backend, and the two lines would
otherwise start the output of every command (and spoil any stdout a caller parses). A
meta-path finder wraps that one module's execution, drops exactly those two notices and writes
anything else the module printed back to stdout, even when the import fails.
"""

from __future__ import annotations

import contextlib
import importlib.abc
import importlib.machinery
import io
import sys
from types import ModuleType
from typing import Optional, Sequence

MODULE = "mujoco.mjx.warp"
NOTICES = ("Failed to import warp:", "Failed to import mujoco_warp:")


def _echo_all_but_notices(text: str) -> None:
    kept = [line for line in text.splitlines(keepends=True) if not line.startswith(NOTICES)]
    sys.stdout.write("".join(kept))


class _QuietLoader(importlib.abc.Loader):
    def __init__(self, loader: importlib.abc.Loader):
        self._loader = loader

    def __getattr__(self, name: str):
        """Everything but module execution (`get_source`, `is_package`, ...) is the real loader's."""
        return getattr(self._loader, name)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> Optional[ModuleType]:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        printed = io.StringIO()
        try:
            with contextlib.redirect_stdout(printed):
                self._loader.exec_module(module)
        finally:
            _echo_all_but_notices(printed.getvalue())


class _QuietWarpFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, name: str, path: Optional[Sequence[str]], target: Optional[ModuleType] = None):
        if name != MODULE:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is not None and spec.loader is not None:
            spec.loader = _QuietLoader(spec.loader)
        return spec


def install() -> None:
    """Put the finder first on `sys.meta_path` (once); a no-op if the module is already loaded."""
    if MODULE in sys.modules or any(isinstance(f, _QuietWarpFinder) for f in sys.meta_path):
        return
    sys.meta_path.insert(0, _QuietWarpFinder())
