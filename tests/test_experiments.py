"""The experiment scripts' plumbing: the results table of several run directories."""

import json
import subprocess
import sys
from pathlib import Path

from experiments.summarize import main as summarize

ROOT = Path(__file__).resolve().parents[1]


def _fake_run(out: Path, name: str, returns: list) -> None:
    run = out / name
    run.mkdir(parents=True)
    evals = [{"env_steps": 100 * (i + 1), "eval_return": r} for i, r in enumerate(returns)]
    summary = dict(env="walker2d", method="lfnd", algo="trpo", seed=0, device="cpu", env_steps=100 * len(returns), train_sps=1234.5, evals=evals)
    (run / "summary.json").write_text(json.dumps(summary))


def test_summarize_tables_final_max_and_curve_mean(tmp_path):
    _fake_run(tmp_path, "a", [10.0, 30.0, 20.0])
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "log.txt").write_text("compiling\nerror: method.delta must be > 0, got 0.0\n")
    assert summarize([str(tmp_path)]) == 0
    rows = {r["name"]: r for r in json.loads((tmp_path / "results.json").read_text())}
    assert (rows["a"]["final_return"], rows["a"]["max_return"], rows["a"]["mean_return"]) == (20.0, 30.0, 20.0)
    assert rows["b"] == dict(name="b", status="no summary", last_line="error: method.delta must be > 0, got 0.0")
    table = (tmp_path / "results.md").read_text()
    assert "| a | walker2d | trpo | lfnd | 0 | 300 | 1,234 | 20.0 | 30.0 | 20.0 |" in table
    assert "| b | no summary: error: method.delta must be > 0, got 0.0 |" in table


def test_summarize_without_runs_is_one_clear_error(tmp_path):
    out = subprocess.run([sys.executable, "-m", "experiments.summarize", str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and out.stderr.strip() == f"error: no run directories under {tmp_path}"
