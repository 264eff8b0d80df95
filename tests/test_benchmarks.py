"""The benchmark harness keeps what it measured when a later case is cut off, and compiles
before it measures."""

import json

import pytest

from benchmarks import common, scaling, seeds, throughput
from conftest import count_compiles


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


def test_programs_are_timed_in_turn_with_their_states_chained():
    """One call of each program per round (warm-up rounds untimed), each fed its own last
    state; rounds after the first timed one stop at the deadline."""
    calls = []

    def program(name):
        def call(state, step):
            calls.append((name, state))
            return state + step, "metrics"

        return call

    runs = [(program("a"), 0, (1,)), (program("b"), 100, (10,))]
    states, times = common.time_in_turn(runs, warmup=1, repeats=2)
    assert calls == [("a", 0), ("b", 100), ("a", 1), ("b", 110), ("a", 2), ("b", 120)]
    assert states == [3, 130] and [len(t) for t in times] == [2, 2]

    calls.clear()
    states, times = common.time_in_turn(runs, warmup=1, repeats=3, deadline=common.Deadline(1e-9))
    assert calls == [("a", 0), ("b", 100), ("a", 1), ("b", 110)]
    assert [len(t) for t in times] == [1, 1]


@pytest.mark.parametrize(
    "module, args",
    [
        (throughput, ["envs=cartpole:jax:ppo+lfnd_ppo"]),
        (scaling, ["env=cartpole", "backend=jax", "num_envs_list=16", "demo_instances=100"]),
        (seeds, ["env=cartpole", "backend=jax", "seeds=2"]),
    ],
)
def test_measuring_compiles_nothing(module, args, monkeypatch, noisy_demos):
    """Every program a benchmark times, and the start states it times them from (`init`,
    `reset`), compile in `compile_programs` before the time budget starts: the measuring causes
    no XLA compile of its own. On the cartpole, with conftest's noisy set as its demos."""
    import lfnd_jax

    monkeypatch.setattr(lfnd_jax, "load_demos", lambda name: noisy_demos)
    s = common.parse_settings(["preset=cpu", "warmup=0", "repeats=1", *args], module.PRESETS, module.__name__.split(".")[-1])
    programs, measure = module.plan(s)
    common.compile_programs(programs, workers=2)
    result, compiles = count_compiles(lambda: measure(common.Deadline(0)))
    assert compiles == 0
    assert result["meta"]["device_kind"]
