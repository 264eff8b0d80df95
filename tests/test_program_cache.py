"""Stored programs (`program_cache`): a warm start traces nothing and trains exactly as an
uncached run; the demonstrations stay data; a bad file or directory only costs the speed-up."""

import dataclasses
import warnings

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from overrides import PENDULUM, SHIPPED_DEMOS

from lfnd_jax import compose_config, host_loop, load_demos, program_cache, save_demos
from lfnd_jax.config import load_run_config, to_train_config


@flax.struct.dataclass
class Pair:
    x: jax.Array
    y: jax.Array
    scale: float = flax.struct.field(pytree_node=False, default=2.0)


def step(p: Pair, bias: jax.Array) -> tuple[Pair, dict]:
    return Pair(p.x * p.scale + bias, p.y - 1, p.scale), {"sum": p.x.sum() + p.y.sum()}


def forbid_exports(monkeypatch) -> None:
    def refuse(*args, **kwargs):
        raise AssertionError("a stored program was traced and exported again")

    monkeypatch.setattr(program_cache.export, "export", refuse)


def args():
    return Pair(jnp.arange(3.0), jnp.ones((2,), jnp.int32)), jnp.float32(0.5)


def test_a_stored_program_is_found_by_a_new_cache_and_gives_jits_results(tmp_path, monkeypatch):
    expected = jax.jit(step)(*args())
    program_cache.ProgramCache(tmp_path, "id").compile("step", step, *args())
    assert len(list(tmp_path.glob("step-*.jaxexport"))) == 1
    forbid_exports(monkeypatch)
    again = program_cache.ProgramCache(tmp_path, "id")
    got = again.compile("step", step, *args(), donate_first=True)(*args())
    jax.tree.map(np.testing.assert_array_equal, got, expected)
    assert again.out_shapes("step", step, *args()) == jax.eval_shape(step, *args())


def test_another_identity_static_field_or_shape_is_another_program(tmp_path):
    cache = program_cache.ProgramCache(tmp_path, "id")
    p, bias = args()
    cache.compile("step", step, p, bias)
    program_cache.ProgramCache(tmp_path, "other").compile("step", step, p, bias)
    cache.compile("step", step, p.replace(scale=3.0), bias)
    cache.compile("step", step, p.replace(x=jnp.arange(4.0)), bias)
    assert len(list(tmp_path.glob("step-*.jaxexport"))) == 4
    got, _ = cache.compile("step", step, p.replace(scale=3.0), bias)(p.replace(scale=3.0), bias)
    np.testing.assert_array_equal(got.x, np.arange(3.0) * 3 + 0.5)


def test_a_corrupt_file_is_exported_again_with_a_warning(tmp_path):
    program_cache.ProgramCache(tmp_path, "id").compile("step", step, *args())
    (stored,) = tmp_path.glob("step-*.jaxexport")
    stored.write_bytes(b"not a program")
    with pytest.warns(UserWarning, match="ignoring the stored program"):
        got = program_cache.ProgramCache(tmp_path, "id").compile("step", step, *args())(*args())
    jax.tree.map(np.testing.assert_array_equal, got, jax.jit(step)(*args()))
    assert stored.read_bytes() != b"not a program"


def test_an_unwritable_directory_warns_and_still_compiles(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.warns(UserWarning, match="could not store the program"):
        got = program_cache.ProgramCache(blocker / "programs", "id").compile("step", step, *args())(*args())
    jax.tree.map(np.testing.assert_array_equal, got, jax.jit(step)(*args()))


def test_calling_with_another_tree_is_a_clear_error(tmp_path):
    compiled = program_cache.ProgramCache(tmp_path, "id").compile("step", step, *args())
    with pytest.raises(ValueError, match="program 'step' was compiled for arguments"):
        compiled(args()[0].replace(scale=3.0), args()[1])


@pytest.fixture
def cache_dir():
    """Sets JAX's `jax_compilation_cache_dir` for a test; puts the suite's back after it."""
    before = jax.config.jax_compilation_cache_dir
    yield lambda value: jax.config.update("jax_compilation_cache_dir", value)
    jax.config.update("jax_compilation_cache_dir", before)


def test_the_identity_leaves_out_only_the_seed_demos_and_run_dir(cache_dir):
    cfg = to_train_config(compose_config(PENDULUM))
    cache_dir("/some/cache")
    identity = lambda c: program_cache.for_config(c).identity
    assert identity(dataclasses.replace(cfg, seed=7, demos="/a/set.npz", run_dir="/elsewhere")) == identity(cfg)
    assert identity(dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, clip_eps=0.1))) != identity(cfg)
    assert program_cache.for_config(cfg).directory == program_cache.Path("/some/cache") / program_cache.SUBDIR
    cache_dir(None)
    assert program_cache.for_config(cfg) is None


class Interrupt(Exception):
    pass


def test_a_warm_start_traces_nothing_and_trains_as_an_uncached_run(tmp_path, monkeypatch):
    """Three runs of one config: uncached, exporting, from the stored programs; one stopped after
    its first chunk and resumed, from the stored programs; then a set of the same shapes but other
    actions, from the stored programs and uncached: equal metrics, which differ from the first
    set's (the set is an argument, not a constant of the stored program)."""
    programs = tmp_path / "programs"
    monkeypatch.setattr(program_cache, "SUBDIR", str(programs))  # absolute: under the test's tmp_path
    other = load_demos("inverted_pendulum")
    other = other.replace(actions=-other.actions)
    other_path = save_demos(other, tmp_path / "negated.npz")
    overrides = PENDULUM + ["num_timesteps=2e3"]
    quiet = dict(log=lambda line: None)

    lines = []

    def metrics(name: str, demos: str, stored: bool) -> bytes:
        lines.clear()
        host_loop.run(compose_config(overrides + [f"demos={demos}"]), tmp_path / name, log=lines.append, stored_programs=stored)
        return (tmp_path / name / "metrics.csv").read_bytes()

    def stop(e, state, evaluation):
        raise Interrupt

    shipped = SHIPPED_DEMOS.split("=", 1)[1]
    plain = metrics("plain", shipped, False)
    assert not programs.exists()
    assert metrics("exporting", shipped, True) == plain
    assert any(line.endswith(f"(stored programs in {programs}: traced and stored evaluate, init, iterations)") for line in lines), lines
    assert sorted(p.name.split("-")[0] for p in programs.iterdir()) == ["evaluate", "init", "iterations"]
    with monkeypatch.context() as m, warnings.catch_warnings():
        warnings.simplefilter("error")
        forbid_exports(m)
        assert metrics("stored", shipped, True) == plain
        assert any(line.endswith(f"(stored programs in {programs}: read evaluate, init, iterations)") for line in lines), lines
        with pytest.raises(Interrupt):
            host_loop.run(compose_config(overrides + [SHIPPED_DEMOS]), tmp_path / "cut", stored_programs=True, on_eval=stop, **quiet)
        host_loop.run(load_run_config(tmp_path / "cut"), tmp_path / "cut", resume=True, stored_programs=True, **quiet)
        assert (tmp_path / "cut" / "metrics.csv").read_bytes() == plain
        negated = metrics("stored_negated", str(other_path), True)
    assert negated != plain
    assert metrics("plain_negated", str(other_path), False) == negated


def test_a_function_that_cannot_be_exported_is_traced_with_a_warning(tmp_path):
    def with_callback(p: Pair, bias: jax.Array) -> tuple[Pair, dict]:
        x = jax.pure_callback(lambda v: np.asarray(v) + 1, jax.ShapeDtypeStruct(p.x.shape, p.x.dtype), p.x)
        return step(p.replace(x=x), bias)

    cache = program_cache.ProgramCache(tmp_path, "id")
    with pytest.warns(UserWarning, match="program 'cb' could not be exported"):
        got = cache.compile("cb", with_callback, *args())(*args())
    jax.tree.map(np.testing.assert_array_equal, got, jax.jit(with_callback)(*args()))
    assert not list(tmp_path.glob("cb-*"))
