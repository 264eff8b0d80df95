"""The CLIs keep compiled programs in a persistent cache by default, and respect the user's choice."""

import os
import subprocess
import sys
from pathlib import Path

import jax
import pytest
from overrides import PENDULUM

from lfnd_jax import compile_cache, program_cache

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def no_configured_cache(monkeypatch):
    """jax as a user's process sees it with no cache configured; the suite's own is restored."""
    before = jax.config.jax_compilation_cache_dir
    monkeypatch.delenv(compile_cache.ENV_VAR, raising=False)
    jax.config.update("jax_compilation_cache_dir", None)
    yield
    jax.config.update("jax_compilation_cache_dir", before)


def test_default_dir_follows_xdg_cache_home(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert compile_cache.default_dir() == tmp_path / "lfnd_jax" / "jax"
    monkeypatch.setenv("XDG_CACHE_HOME", "")
    assert compile_cache.default_dir() == Path.home() / ".cache" / "lfnd_jax" / "jax"


def test_the_default_is_set_only_when_the_user_chose_nothing(no_configured_cache, monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert compile_cache.use_default() == str(tmp_path / "lfnd_jax" / "jax")
    jax.config.update("jax_compilation_cache_dir", "/their/cache")
    assert compile_cache.use_default() == "/their/cache"
    monkeypatch.setenv(compile_cache.ENV_VAR, "")  # an empty variable: the user turned the cache off
    jax.config.update("jax_compilation_cache_dir", "")
    assert compile_cache.use_default() is None
    assert jax.config.jax_compilation_cache_dir == ""


def test_train_cli_fills_the_default_cache(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != compile_cache.ENV_VAR}
    env.update(PYTHONPATH=str(ROOT), XDG_CACHE_HOME=str(tmp_path / "xdg"))
    args = [*PENDULUM, "method=rl", "num_timesteps=1280", "size.num_evals=1", f"run_dir={tmp_path / 'run'}"]
    out = subprocess.run([sys.executable, "-m", "lfnd_jax.train", *args], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    cached = sorted(p.name.split("-")[0] for p in (tmp_path / "xdg" / "lfnd_jax" / "jax").iterdir())
    # the loop's programs, compiled from the stored programs (`program_cache`) kept beside them
    assert {"jit_iterations", "jit_evaluate", "jit_init", program_cache.SUBDIR} <= set(cached), cached
