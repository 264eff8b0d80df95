"""JAX's persistent compilation cache, on by default for the command-line tools.

Compiling a training program is most of a short run's time (inverted_pendulum LfND-PPO on a
2-core CPU: 65 s to compile, 4 s to train; 20 s to start with the cache warm), so the CLIs
(`lfnd_jax.train`, `.evaluate`, `.render`, `.demos`, `.demos.train_experts`) keep compiled
programs in `$XDG_CACHE_HOME/lfnd_jax/jax` (default `~/.cache/lfnd_jax/jax`) unless the user
chose otherwise: a set `JAX_COMPILATION_CACHE_DIR` (an empty one turns the cache off) or a
`jax_compilation_cache_dir` already configured is left alone. Importing the library changes
nothing; this is the CLIs' default only.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

ENV_VAR = "JAX_COMPILATION_CACHE_DIR"


def default_dir() -> Path:
    """`$XDG_CACHE_HOME/lfnd_jax/jax`, with `~/.cache` when XDG_CACHE_HOME is unset or empty."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "lfnd_jax" / "jax"


def use_default() -> Optional[str]:
    """Point JAX's persistent cache at `default_dir()` unless the user configured one; returns
    the directory in use (None: cache off)."""
    import jax

    if ENV_VAR in os.environ or jax.config.jax_compilation_cache_dir is not None:
        return jax.config.jax_compilation_cache_dir or None
    jax.config.update("jax_compilation_cache_dir", str(default_dir()))
    return jax.config.jax_compilation_cache_dir
