"""`python -m lfnd_jax.train` as a user runs it: progress, run directory, clear errors."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

from overrides import PENDULUM

from lfnd_jax import save_demos
from lfnd_jax.provenance import git_revision

ROOT = Path(__file__).resolve().parents[1]


def cli(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-m", "lfnd_jax.train", *args], capture_output=True, text=True, cwd=cwd or ROOT, env=env, timeout=900
    )


def test_lfnd_run_prints_progress_and_writes_run_directory(tmp_path, noisy_demos):
    demo_file = save_demos(noisy_demos, tmp_path / "demos.npz")
    run_dir = tmp_path / "run"
    out = cli(*PENDULUM, "method=lfnd", f"demos={demo_file}", f"run_dir={run_dir}")
    assert out.returncode == 0, out.stderr[-3000:]
    lines = out.stdout.splitlines()
    progress = [line for line in lines if line.startswith("[eval ")]
    assert len(progress) == 4, out.stdout
    for line in progress:
        for field in ("steps ", " SPS", "eval return ", "w mean ", "w>0 ", "AUROC ", "ETA "):
            assert field in line, line
    header = next(line for line in lines if line.startswith("lfnd_jax: "))
    assert "size=tiny" in header and "demos: 8 trajectories" in header
    for name in ("config.yaml", "metrics.csv", "final_params.msgpack", "learning_curve.png"):
        assert (run_dir / name).stat().st_size > 0, name
    assert (run_dir / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    assert len(rows) == 64 and rows[-1]["env_steps"] == str(64 * 320)
    assert rows[-1]["eval_return"] != "" and rows[0]["eval_return"] == ""
    assert "method:\n  name: lfnd" in (run_dir / "config.yaml").read_text().replace("\r", "")
    assert json.loads((run_dir / "summary.json").read_text())["git"] == git_revision()


def test_default_env_walker2d_mjx_starts(tmp_path):
    """The README's main command on a tiny budget: walker2d on MJX, default method (lfnd) with
    the shipped demonstration set and no other argument."""
    out = cli("env=walker2d", "size=tiny", "num_timesteps=1280", "size.num_evals=1", f"run_dir={tmp_path}")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "env=walker2d (mjx)" in out.stdout and "method=lfnd" in out.stdout and "[eval 1/1]" in out.stdout
    assert "demos: 10 trajectories" in out.stdout
    assert (tmp_path / "metrics.csv").exists()


def test_train_return_text_says_when_no_episode_ended():
    import numpy as np

    from lfnd_jax.host_loop import train_return_text

    rl = {"loss_value": np.array([1.0, 1.0])}
    assert train_return_text({**rl, "train_episode_return": np.array([np.nan, 10.0, 20.0])}) == "train return 15.0"
    assert train_return_text({**rl, "train_episode_return": np.array([np.nan, np.nan])}) == "no training episode ended"
    il = {"loss_demo": np.array([0.9, 0.75]), "train_episode_return": np.array([np.nan, np.nan])}
    assert train_return_text(il) == "no rollout (IL), demo NLL 0.750"
    runs = {**il, "loss_demo": np.array([[0.9, 0.5], [0.9, 1.0]])}  # a sweep's [seed, iteration]
    assert train_return_text(runs) == "no rollout (IL), demo NLL 0.750"
