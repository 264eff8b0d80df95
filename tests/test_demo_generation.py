"""Expert/immature training and noisy demo-set generation (CPU, on the cartpole), and the shipped sets."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fresh_main import run_main
from overrides import PENDULUM

from lfnd_jax import load_demos
from lfnd_jax.config import ENV_NAMES, ConfigError
from lfnd_jax.demos import POLICY_DIR, DemoError
from lfnd_jax.demos.__main__ import DemosConfig, make_demos
from lfnd_jax.demos.train_experts import pick_immature, train_experts
from lfnd_jax.policy_io import load_policy

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def policies(tmp_path_factory):
    out = tmp_path_factory.mktemp("policies")
    written = train_experts(PENDULUM, out)
    return written


def demos_cfg(policies, tmp_path, **kw):
    base = dict(
        env="cartpole",
        backend="jax",
        num_trajectories=4,
        noise_ratio=0.5,
        expert=str(policies["expert"]),
        immature=str(policies["immature"]),
        out=str(tmp_path / "demos.npz"),
        episode_length=200,
    )
    base.update(kw)
    return DemosConfig(**base)


def test_shipped_inverted_pendulum_set_loads_and_matches_its_card():
    demos = load_demos("inverted_pendulum", 4, 1, 1000)
    assert demos.num_trajectories == 10 and demos.noisy.sum() == 5
    returns = demos.returns()
    # The card (lfnd_jax/data/DEMOS.md): clean trajectories from the expert, noisy ones from the
    # immature snapshot, which falls well before the time limit.
    assert returns[~demos.noisy].min() > returns[demos.noisy].max()
    np.testing.assert_allclose(demos.meta["trajectory_returns"], returns)
    expert = load_policy(ROOT / "lfnd_jax/data/policies/inverted_pendulum/expert.msgpack")
    assert expert.meta["eval_return"] > load_policy(ROOT / "lfnd_jax/data/policies/inverted_pendulum/immature.msgpack").meta["eval_return"]


@pytest.mark.parametrize("env_name", ENV_NAMES)
def test_every_env_ships_a_set_and_its_policies(env_name):
    """`load_demos(name)` on an install: 10 trajectories, 5 from the immature policy, sized as
    the env the source policies (shipped beside it) were trained on; the expert beats the
    immature one."""
    policies = {role: load_policy(POLICY_DIR / env_name / f"{role}.msgpack") for role in ("expert", "immature")}
    sizes = policies["expert"].meta["obs_size"], policies["expert"].meta["action_size"]
    demos = load_demos(env_name, *sizes, 1000)
    assert demos.num_trajectories == 10 and demos.noisy.sum() == 5 and demos.meta["env"] == env_name
    returns = demos.returns()
    assert returns[~demos.noisy].mean() > returns[demos.noisy].mean()
    assert policies["expert"].meta["eval_return"] > policies["immature"].meta["eval_return"]
    assert demos.meta["expert"]["eval_return"] == policies["expert"].meta["eval_return"]


def test_an_env_without_a_shipped_set_is_one_clear_error(monkeypatch, tmp_path):
    """What an install missing an env's set says, whichever env."""
    import lfnd_jax.demos

    monkeypatch.setattr(lfnd_jax.demos, "DATA_DIR", tmp_path)
    with pytest.raises(DemoError, match=r"^no shipped demonstration set for env 'walker2d' yet \(looked for .*walker2d.npz\); pass demos=PATH"):
        load_demos("walker2d")


def test_pick_immature_is_closest_to_a_third_of_the_way_from_the_untrained_return():
    assert pick_immature([10.0, 100.0, 35.0, 60.0, 30.0], expert_index=1) == 2  # |35 - 100/3| < |30 - 100/3|
    assert pick_immature([5.0], expert_index=0) == 0
    # humanoidstandup-like: the untrained policy scores 80, so the target is 80 + (110 - 80)/3 = 90.
    assert pick_immature([82.0, 110.0, 91.0, 96.0], expert_index=1, floor=80.0) == 2
    assert pick_immature([82.0, 110.0, 91.0, 96.0], expert_index=1) == 0  # the floor-0 target, 36.7, is below them all


def test_expert_and_immature_files(policies):
    expert, immature = load_policy(policies["expert"]), load_policy(policies["immature"])
    assert expert.meta["role"] == "expert" and immature.meta["role"] == "immature"
    assert expert.meta["eval_return"] >= immature.meta["eval_return"]
    assert expert.meta["obs_size"] == 4 and expert.meta["action_size"] == 1
    # Every snapshot was evaluated in the one vmapped program; the files carry the best one's
    # and the one closest to a third of it.
    summary = json.loads((policies["expert"].parent / "run" / "summary.json").read_text())
    returns = [s["eval_return"] for s in summary["snapshots"]]
    assert len(returns) == summary["schedule"]["num_evals"] >= 2 and all(np.isfinite(returns))
    assert expert.meta["eval_return"] == max(returns)
    assert immature.meta["eval_return"] == returns[pick_immature(returns, returns.index(max(returns)), summary["untrained"]["eval_return"])]
    assert (policies["expert"].parent / "run" / "learning_curve.png").stat().st_size > 0


def test_time_budget_stops_training_and_still_writes_the_policies(tmp_path):
    """With the budget spent by the first chunk, that one snapshot is evaluated and becomes both
    policies; the summary says the run stopped early (CLI path, as make_demo_sets.sh calls it)."""
    from lfnd_jax.demos.train_experts import main

    assert main(PENDULUM + [f"out={tmp_path}", "time_budget_s=0"]) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["stopped_early"] and summary["time_budget_s"] == 0.0
    assert len(summary["snapshots"]) == 1 < summary["schedule"]["num_evals"]
    expert, immature = load_policy(tmp_path / "expert.msgpack"), load_policy(tmp_path / "immature.msgpack")
    assert expert.meta["eval_return"] == immature.meta["eval_return"] == summary["snapshots"][0]["eval_return"]
    assert main(PENDULUM + [f"out={tmp_path}", "time_budget_s=soon"]) == 2


def test_generation_is_deterministic_and_flags_the_noise(policies, tmp_path):
    a, path = make_demos(demos_cfg(policies, tmp_path, out=str(tmp_path / "a.npz")))
    b, _ = make_demos(demos_cfg(policies, tmp_path, out=str(tmp_path / "b.npz")))
    c, _ = make_demos(demos_cfg(policies, tmp_path, seed=1, out=str(tmp_path / "c.npz")))
    for field in ("observations", "actions", "rewards", "lengths", "noisy"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert not np.array_equal(a.observations, c.observations)
    assert a.noisy.sum() == 2
    loaded = load_demos(path, 4, 1, 200)
    np.testing.assert_array_equal(loaded.noisy, a.noisy)
    assert loaded.meta["noise"] == "immature" and loaded.meta["seed"] == 0
    assert loaded.meta["expert"]["role"] == "expert"
    np.testing.assert_allclose(loaded.meta["trajectory_returns"], a.returns())


@pytest.mark.parametrize("noise, ratio, expected_noisy", [("gaussian", 0.25, 1), ("random", 1.0, 4), ("immature", 0.0, 0)])
def test_noise_models_and_ratios(policies, tmp_path, noise, ratio, expected_noisy):
    demos, _ = make_demos(demos_cfg(policies, tmp_path, noise=noise, noise_ratio=ratio))
    assert demos.noisy.sum() == expected_noisy
    assert np.abs(demos.actions).max() <= 1.0


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("num_trajectories", 0, "num_trajectories must be >= 1, got 0"),
        ("noise_ratio", -0.1, "noise_ratio must be in [0, 1], got -0.1"),
        ("episode_length", 0, "episode_length must be >= 1, got 0"),
        ("noise", "salt", "unknown noise 'salt'; valid: immature, gaussian, random"),
        ("sigma", 0.0, "sigma must be > 0 for noise=gaussian, got 0.0"),
    ],
)
def test_bad_generation_settings_are_one_clear_error(policies, tmp_path, field, value, message):
    overrides = {field: value, **({"noise": "gaussian"} if field == "sigma" else {})}
    with pytest.raises(ConfigError) as err:
        make_demos(demos_cfg(policies, tmp_path, **overrides))
    assert str(err.value) == message
    assert not (tmp_path / "demos.npz").exists()


def test_cli_rejects_bad_noise_ratio(policies, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    args = [f"{k}={v}" for k, v in vars(demos_cfg(policies, tmp_path, noise_ratio=1.5)).items()]
    out = subprocess.run([sys.executable, "-m", "lfnd_jax.demos", *args], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert out.returncode == 2, out.stderr
    assert "noise_ratio must be in [0, 1], got 1.5" in out.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["noise=salt"], "unknown noise 'salt'; valid: immature, gaussian, random"),
        (["env=walkr2d"], "unknown env 'walkr2d'; valid: cartpole, halfcheetah, hopper, humanoid, humanoidstandup, inverted_pendulum, walker2d"),
        (["env=cartpole", "backend=mjx"], "backend 'mjx' is a brax backend; env 'cartpole' is pure JAX: use backend=jax"),
        (["num_trajectories=abc"], "num_trajectories: Value 'abc' of type 'str' could not be converted to Integer"),
        (["--cfg", "job"], "unknown flag --cfg: the options are key=value (--help lists them)"),
        (["foo=1"], "unknown config key 'foo' (options: env, backend, num_trajectories, noise_ratio, noise, sigma, seed, stochastic, episode_length, expert, immature, out)"),
    ],
)
def test_cli_checks_its_options_before_loading_jax(tmp_path, args, message):
    """A typo costs an interpreter start, not jax's and the env's imports: one line, exit code 2."""
    stdout, stderr = run_main("lfnd_jax.demos.__main__", args, tmp_path, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert stdout == ["2", "False"], stderr
    assert stderr == f"error: {message}\n"
    assert not list(tmp_path.iterdir())
