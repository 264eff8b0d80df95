"""The benchmark harness keeps what it measured when a later case is cut off."""

import json

import pytest

from benchmarks import common, throughput


def test_throughput_saves_its_figures_before_braxs_ppo_runs(tmp_path, monkeypatch, noisy_demos):
    """Brax's PPO runs last and longest; the file written before it starts holds every figure of
    ours, marked incomplete, so a device command stopped during brax's run keeps them. On the
    cartpole (brax's PPO never starts here), whose LfND cases get conftest's noisy set in place
    of a shipped one (it has none)."""
    import lfnd_jax

    monkeypatch.setattr(lfnd_jax, "load_demos", lambda name: noisy_demos)
    seen = {}

    def cut_off(s, trainer):
        seen.update(json.loads((tmp_path / "throughput.json").read_text()))
        raise RuntimeError("brax cut off")

    monkeypatch.setattr(throughput, "brax_case", cut_off)
    s = common.parse_settings(
        ["preset=cpu", "envs=cartpole:jax:all", "repeats=1", f"out={tmp_path}"], throughput.PRESETS, "throughput"
    )
    with pytest.raises(RuntimeError, match="brax cut off"):
        throughput.run(s)
    assert seen["incomplete"] == "cartpole: brax's PPO was still running"
    res = seen["envs"]["cartpole"]
    assert [t["label"] for t in res["trainers"]] == ["ppo", "lfnd_ppo", "lfnd_trpo"]
    assert all(t["sps"] > 0 for t in res["trainers"]) and res["env_step"]["sps"] > 0
    assert res["ratios"]["lfnd_ppo_over_ppo"] > 0 and res["ratios"]["ppo_over_brax_ppo"] is None
