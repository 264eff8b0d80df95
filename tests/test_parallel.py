"""Data parallelism (lfnd_jax.parallel): 1 vs 2 (forced host) devices, and 2 processes of one
device each (`distributed=true`), give the same run."""

import json
import os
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


@pytest.fixture(scope="module")
def two_process_runs(tmp_path_factory):
    """tests/multiprocess_run.py as processes 0 and 1 of one run, each with one CPU device, each
    given its own run directory (only process 0 may write one)."""
    with socket.socket() as s:
        s.bind(("localhost", 0))
        port = s.getsockname()[1]
    tmp = tmp_path_factory.mktemp("two_processes")
    procs = []
    for pid in (0, 1):
        env = cpu_subprocess_env(JAX_COORDINATOR_ADDRESS=f"localhost:{port}", JAX_NUM_PROCESSES="2", JAX_PROCESS_ID=str(pid))
        cmd = [sys.executable, str(ROOT / "tests" / "multiprocess_run.py"), str(tmp / f"run{pid}")]
        procs.append(subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    outs = [p.communicate(timeout=900) for p in procs]
    for p, (_, err) in zip(procs, outs):
        assert p.returncode == 0, err[-4000:]
    return [json.loads(out.strip().splitlines()[-1]) for out, _ in outs]


def test_two_processes_match_two_devices_of_one(two_process_runs, two_device_runs):
    """Each process steps half the envs on its one device; the metrics, replicated, are the same
    on both and match the one-process 2-device run (and so the 1-device one) up to float order."""
    one = two_device_runs["runs"]["1"]
    for r in two_process_runs:
        assert (r["processes"], r["local_devices"], r["summary_num_devices"], r["obs_devices"]) == (2, 1, 2, 2)
        assert r["obs_local_shard_shapes"] == [[len(one["final_obs"]) // 2, len(one["final_obs"][0])]]
        for k in one["rows"]:
            np.testing.assert_allclose(r["rows"][k], one["rows"][k], rtol=1e-4, atol=1e-6, err_msg=k)
    halves = [r["final_obs"] for r in sorted(two_process_runs, key=lambda r: r["process"])]
    np.testing.assert_allclose(halves[0] + halves[1], one["final_obs"], rtol=1e-4, atol=1e-5)


def test_only_process_0_logs_and_writes_the_run_directory(two_process_runs):
    first, second = sorted(two_process_runs, key=lambda r: r["process"])
    assert first["log_lines"] > 0 and {"config.yaml", "metrics.csv", "summary.json", "final_policy.msgpack"} <= set(first["files"])
    assert (second["log_lines"], second["files"]) == (0, [])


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
