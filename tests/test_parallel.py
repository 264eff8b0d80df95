"""Data parallelism (lfnd_jax.parallel): 1 vs 2 (forced host) devices, and 2 processes of one
device each (`distributed=true`), give the same run."""

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lfnd_jax import ConfigError
from lfnd_jax.parallel import resolve_num_devices

ROOT = Path(__file__).resolve().parents[1]


def cpu_subprocess_env(**extra: str) -> dict:
    """This process's environment for a CPU-only script that imports lfnd_jax from ROOT, plus `extra`."""
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p))
    env.pop("XLA_FLAGS", None)
    return {**env, **extra}


@pytest.fixture(scope="module")
def two_device_runs():
    """tests/parallel_run.py in a process that sees 2 CPU devices."""
    env = cpu_subprocess_env(XLA_FLAGS="--xla_force_host_platform_device_count=2")
    proc = subprocess.run([sys.executable, str(ROOT / "tests" / "parallel_run.py")], env=env, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def two_processes(run_dirs: tuple[Path, Path], mode: str) -> list[dict]:
    """tests/multiprocess_run.py `mode` as processes 0 and 1 of one run on localhost, each with
    one CPU device, process i given `run_dirs[i]`; their JSON, in process order."""
    outs = launch_two(run_dirs, mode)
    for returncode, _, err in outs:
        assert returncode == 0, err[-4000:]
    return [json.loads(out.strip().splitlines()[-1]) for _, out, _ in outs]


def launch_two(run_dirs: tuple[Path, Path], mode: str) -> list[tuple[int, str, str]]:
    """The two processes of `two_processes`: (exit code, stdout, stderr) of each."""
    with socket.socket() as s:
        s.bind(("localhost", 0))
        port = s.getsockname()[1]
    procs = []
    for pid in (0, 1):
        env = cpu_subprocess_env(JAX_COORDINATOR_ADDRESS=f"localhost:{port}", JAX_NUM_PROCESSES="2", JAX_PROCESS_ID=str(pid))
        cmd = [sys.executable, str(ROOT / "tests" / "multiprocess_run.py"), str(run_dirs[pid]), mode]
        procs.append(subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    outs = [p.communicate(timeout=900) for p in procs]
    return [(p.returncode, out, err) for p, (out, err) in zip(procs, outs)]


@pytest.fixture(scope="module")
def two_process_runs(tmp_path_factory):
    """One run of 2 processes, each given its own run directory (only process 0 may write one)."""
    tmp = tmp_path_factory.mktemp("two_processes")
    return two_processes((tmp / "run0", tmp / "run1"), "plain")


@pytest.fixture(scope="module")
def two_process_resumed(tmp_path_factory):
    """The same run of 2 processes in one shared run directory, stopped after its first eval
    (checkpointed), then resumed by 2 new processes; the checkpoints' steps between the two."""
    shared = tmp_path_factory.mktemp("two_processes_shared") / "run"
    cut = two_processes((shared, shared), "cut")
    steps = sorted(int(p.name) for p in (shared / "checkpoints").iterdir())
    return cut, steps, two_processes((shared, shared), "resume"), shared


def test_two_processes_match_two_devices_of_one(two_process_runs, two_device_runs):
    """Each process steps half the envs on its one device; the metrics, replicated, are the same
    on both and match the one-process 2-device run (and so the 1-device one) up to float order."""
    one = two_device_runs["runs"]["1"]
    for r in two_process_runs:
        assert (r["processes"], r["local_devices"], r["summary_num_devices"], r["obs_devices"]) == (2, 1, 2, 2)
        assert r["obs_local_shard_shapes"] == [[len(one["final_obs"]) // 2, len(one["final_obs"][0])]]
        for k in one["rows"]:
            np.testing.assert_allclose(r["rows"][k], one["rows"][k], rtol=1e-4, atol=1e-6, err_msg=k)
    halves = [r["final_obs"] for r in two_process_runs]
    np.testing.assert_allclose(halves[0] + halves[1], one["final_obs"], rtol=1e-4, atol=1e-5)


def test_only_process_0_logs_and_writes_the_run_directory(two_process_runs):
    first, second = two_process_runs
    assert first["log_lines"] and {"config.yaml", "metrics.csv", "summary.json", "final_policy.msgpack"} <= set(first["files"])
    assert (second["log_lines"], second["files"]) == ([], [])


def test_two_processes_resume_from_their_checkpoint(two_process_runs, two_process_resumed):
    """Both processes save the whole run (both env shards) once, in the shared directory; both
    restore it, and the resumed run's curves and final envs are the uninterrupted run's."""
    cut, steps, resumed, shared = two_process_resumed
    assert [r.get("interrupted") for r in cut] == [True, True]
    assert steps == [2]  # SHORT: 2 iterations per eval
    first, second = resumed
    assert any(line.startswith(f"resumed from {shared / 'checkpoints' / '2'} (1/2 evals done)") for line in first["log_lines"])
    assert second["log_lines"] == []
    for r, plain in zip(resumed, two_process_runs):
        assert r["rows"] == plain["rows"] and r["eval_returns"] == plain["eval_returns"]
        np.testing.assert_array_equal(r["final_obs"], plain["final_obs"])
    assert {"metrics.csv", "summary.json", "final_policy.msgpack", "checkpoints"} <= set(first["files"])


def test_processes_that_see_different_checkpoints_stop(two_process_resumed, tmp_path):
    """Process 1 resumes from a copy of the run directory without its checkpoints (as on a
    filesystem the hosts do not share): both stop with one ConfigError, neither trains."""
    *_, shared = two_process_resumed
    (tmp_path / "copy").mkdir()
    shutil.copy(shared / "config.yaml", tmp_path / "copy")
    outs = launch_two((shared, tmp_path / "copy"), "resume")
    for (returncode, out, err), d in zip(outs, (shared, tmp_path / "copy")):
        assert returncode != 0 and "{" not in out  # no JSON: the run raised before training
        assert err.strip().splitlines()[-1].endswith(
            f"ConfigError: the processes see different checkpoints in {d / 'checkpoints'} (process 0: 4, process 1: none): "
            "run_dir must be on a filesystem every process shares"
        ), err[-2000:]


def test_two_devices_match_one(two_device_runs):
    """Same loss curve and env state up to float-sum order; rtol 1e-4 (float32 all-reduce vs one
    device's sums, compounded over 4 iterations x 16 Adam steps)."""
    one, two = two_device_runs["runs"]["1"], two_device_runs["runs"]["2"]
    assert two_device_runs["device_count"] == 2
    for k in one["rows"]:
        np.testing.assert_allclose(two["rows"][k], one["rows"][k], rtol=1e-4, atol=1e-6, err_msg=k)
    np.testing.assert_allclose(two["final_obs"], one["final_obs"], rtol=1e-4, atol=1e-5)


def test_env_state_is_sharded(two_device_runs):
    one, two = two_device_runs["runs"]["1"], two_device_runs["runs"]["2"]
    assert (one["obs_devices"], one["summary_num_devices"]) == (1, 1)
    assert (two["obs_devices"], two["summary_num_devices"]) == (2, 2)
    num_envs = two["obs_shape"][0]
    assert two["obs_shard_shapes"] == [[num_envs // 2, two["obs_shape"][1]]]
    assert two["params_replicated"]


def test_each_program_compiles_at_most_once(two_device_runs):
    """run() compiles init, iterations and evaluate once per run (0 on a persistent-cache hit), on
    1 and on 2 devices: the evaluation chunk never recompiles after the first."""
    for n, r in two_device_runs["runs"].items():
        assert all(count <= 1 for count in r["compiles"].values()), (n, r["compiles"])


def test_bad_device_counts_are_config_errors(two_device_runs):
    errors = two_device_runs["errors"]
    assert "must divide size.num_envs=9" in errors["not_dividing"]
    assert "only 2 local device(s)" in errors["too_many"]


def test_resolve_num_devices():
    assert resolve_num_devices(None, 16, available=1)[0] == 1
    assert resolve_num_devices(None, 16, available=4)[0] == 4
    assert resolve_num_devices(None, 18, available=4)[0] == 1
    assert resolve_num_devices(2, 16, available=4)[0] == 2
    with pytest.raises(ConfigError, match="must divide"):
        resolve_num_devices(3, 16, available=4)
    with pytest.raises(ConfigError, match="only 1 local device"):
        resolve_num_devices(2, 16, available=1)
