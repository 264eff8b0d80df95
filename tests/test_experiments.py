"""The experiment scripts' plumbing: the results table of several run directories."""

import fcntl
import json
import os
import shutil
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import jax
import numpy as np
import pytest
from fresh_main import run_main

from experiments.noise_identification import NoiseIdConfig, checked_runs, main as noise_id_main
from experiments.noise_ratio import comparison, improvement_ratios, main as noise_ratio_main, stopped_early, write as write_noise_ratio
from experiments.options import STUDIES, SweepConfig, resolved, resolved_variants
from experiments import partial
from experiments.programs import Group, compile_all, demo_set, demo_sets, earlier_evaluations, eval_reserve, mean_per_eval, program, program_budget, rollouts_last, run_program
from experiments.report import main as report_main, report, result_files
from experiments.slim_wheels import main as slim_wheels_main
from experiments.stage import read_folders, stage
from experiments.summarize import main as summarize
from experiments.sweep import main as sweep_main
from experiments.tables import main as tables_main, render as render_tables
from experiments.weight_groups import instance_groups, trajectory_groups
from lfnd_jax import Demonstrations, load_demos, make_env, make_train_fn, save_demos
from lfnd_jax.demos import digest

ROOT = Path(__file__).resolve().parents[1]
# The shipped inverted_pendulum expert and immature policies: sized for the cartpole (obs 4,
# action 1), the sets these tests regenerate from them are rolled out on it.
POLICIES = f"policies={ROOT / 'lfnd_jax/data/policies/inverted_pendulum'}"


def _fake_run(out: Path, name: str, returns: list) -> None:
    run = out / name
    run.mkdir(parents=True)
    evals = [{"env_steps": 100 * (i + 1), "eval_return": r} for i, r in enumerate(returns)]
    summary = dict(env="walker2d", method="lfnd", algo="trpo", seed=0, device="cpu", env_steps=100 * len(returns), train_sps=1234.5, evals=evals)
    (run / "summary.json").write_text(json.dumps(summary))


def test_per_evaluation_means_skip_nan_iterations_without_warnings():
    """A sweep's iteration stats are averaged per evaluation as `np.nanmean` does (NaN skipped, an
    infinite value kept); an evaluation with no value (IL has no rollout, so no train return) is
    NaN, and numpy is not asked for an empty mean (its RuntimeWarning used to appear in every IL
    sweep's log)."""
    x = np.array([[[1.0, np.nan, 3.0], [np.nan, np.nan, np.nan]], [[4.0, 4.0, 7.0], [np.inf, 2.0, np.nan]]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = mean_per_eval(x)
    np.testing.assert_array_equal(got, [[2.0, np.nan], [5.0, np.inf]])
    valued = x[:, :1]  # every evaluation has a value: numpy's own nanmean, no warning to avoid
    np.testing.assert_array_equal(mean_per_eval(valued), np.nanmean(valued, axis=2))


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


SWEEP_OPTIONS = "study, variants, env, algo, seeds, out, noise_ratio, demo_seed, policies, compile_workers, train_while_compiling, merge_weightings, time_budget_s, deadline_s, eval_reserve_s, evaluate_stopped"


@pytest.mark.parametrize(
    "module, args, message",
    [
        ("experiments.sweep", ["stdy=table"], f"unknown option 'stdy=table'; valid: {SWEEP_OPTIONS} (trainer overrides go after --)"),
        ("experiments.sweep", ["study=bogus"], "unknown study 'bogus'; valid: table, weighting"),
        ("experiments.sweep", ["variants=rl,nope"], "unknown variant(s) nope of study table; valid: rl, lfnd_now, il, lba, pofd, lfnd"),
        ("experiments.sweep", ["seeds=two"], "option seeds: 'two' is not an integer"),
        ("experiments.sweep", ["seeds=0"], "seeds must be >= 1, got 0"),
        ("experiments.sweep", ["time_budget_s=0"], "time_budget_s must be > 0 seconds (or none), got 0"),
        ("experiments.sweep", ["deadline_s=-5"], "deadline_s must be > 0 seconds (or none), got -5"),
        ("experiments.sweep", ["eval_reserve_s=-1"], "eval_reserve_s must be >= 0 seconds, got -1"),
        ("experiments.sweep", ["evaluate_stopped=2"], "evaluate_stopped must be 0 or 1, got 2"),
        ("experiments.sweep", ["train_while_compiling=2"], "train_while_compiling must be 0, 1 or none, got 2"),
        ("experiments.sweep", ["env=bogus"], "unknown env 'bogus'; valid: cartpole, halfcheetah, hopper, humanoid, humanoidstandup, inverted_pendulum, walker2d"),
        ("experiments.sweep", ["--", "size=huge"], "unknown size 'huge'; valid: auto, cpu, gpu, tiny"),
        ("experiments.sweep", ["env=cartpole", "--", "foo=1"], "unknown config key 'foo' (python -m lfnd_jax.train --cfg job lists the keys)"),
        (
            "experiments.sweep",
            ["env=cartpole", "--", "size=tiny", "size.num_envs=5"],
            "size.num_envs (5) must divide size.batch_size * size.num_minibatches (64)",
        ),
        (
            "experiments.sweep",
            ["study=weighting", "variants=linear20,log", "env=cartpole", "--", "size=tiny", "method.delta=20"],
            "variant log (method=lfnd method.weighting=log): method.delta is the linear weighting's (Eq. 6) "
            "and method.weighting is 'log': drop method.delta or set method.weighting=linear",
        ),
        (
            "experiments.sweep",
            ["study=weighting", "variants=linear10,linear20", "env=cartpole", "--", "size=tiny", "method.delta=20"],
            "trainer override method.delta=20 would be replaced by variant linear10's own method.delta=10: drop it, or leave linear10 out (variants=)",
        ),
        (
            "experiments.sweep",
            ["variants=rl,lfnd_now,lfnd", "env=cartpole", "--", "size=tiny", "method.lam=0.5"],
            "variant rl (method=rl): method.lam does not apply to method=rl, which reads no method.* keys; "
            "method.lam is for method=lfnd/lfnd_now",
        ),
        ("experiments.noise_ratio", ["ratios=0,a"], "ratios must be a comma list of numbers, got '0,a'"),
        ("experiments.noise_ratio", ["variants=rl,lfnd,nope"], "unknown variant(s) nope of study table; valid: rl, lfnd_now, il, lba, pofd, lfnd"),
        ("experiments.noise_ratio", ["--", "algo=sac"], "unknown algo 'sac'; valid: ppo, trpo"),
        ("experiments.noise_ratio", ["from_dirs=/nonexistent"], "from_dirs: /nonexistent is not a folder"),
        ("experiments.noise_ratio", ["from_dirs=/", "--", "size=tiny"], "from_dirs compares finished runs; the trainer overrides size=tiny would change nothing: drop them"),
        ("experiments.noise_ratio", ["sets_only=2"], "sets_only must be 0 or 1, got 2"),
        ("experiments.noise_ratio", ["sets_only=1", "from_dirs=/"], "sets_only generates a study's sets and from_dirs compares finished runs: give one"),
        ("experiments.stage", [], "cells=ENV:ALGO[,ENV:ALGO...] is required, e.g. cells=walker2d:trpo"),
        ("experiments.stage", ["cells=walker2d:a2c"], "cells: 'walker2d:a2c' is not ENV:ALGO with ALGO ppo or trpo"),
        ("experiments.stage", ["cells=walker2d:trpo", "folders=2"], "folders must be 0 or 1, got 2"),
        ("experiments.stage", ["cells=walker2d:trpo", "--", "size=tiny"], "experiments.stage takes no trainer overrides (nothing after --)"),
        ("experiments.noise_identification", ["groupz=3"], "unknown option 'groupz=3'; valid: env, algo, seeds, groups, group_by, out (trainer overrides go after --)"),
        ("experiments.noise_identification", ["groups=1"], "groups must be >= 2, got 1"),
        ("experiments.noise_identification", ["group_by=episode"], "group_by must be one of instance, trajectory, got 'episode'"),
        ("experiments.noise_identification", ["seeds=1.5"], "option seeds: '1.5' is not an integer"),
        ("experiments.noise_identification", ["--", "size=tiny", "method.delta=0"], "method.delta must be > 0, got 0.0"),
    ],
)
def test_experiment_clis_check_their_options_before_loading_jax(tmp_path, module, args, message):
    """A typo, in a script's options or in the trainer's overrides after `--`, costs an
    interpreter start, not jax's and brax's imports: one line, exit code 2, nothing written."""
    argv = [f"out={tmp_path}", *args]
    stdout, stderr = run_main(module, argv, ROOT)
    assert stdout == ["2", "False"], stderr
    assert stderr == f"error: {message}\n"
    assert not list(tmp_path.iterdir())


def test_a_program_continued_from_its_partial_matches_one_run_through(tmp_path):
    """Stopped after its first of 3 evaluations by a time budget, handed to `on_stop` before
    its evaluation (here the evaluation then fails, as in a process killed during it), saved
    (`experiments.partial`) and continued from the saved states, a program's curves, iteration
    metrics and final states are bit for bit those of the same compiled program run through; a
    run through calls no `on_stop`; a partial that does not fit the program (here: a 2-seed
    program given the 1-seed one's) is reported and not used."""
    cfg, _ = resolved(["env=cartpole", "algo=ppo", "method=rl", "size=tiny", "num_timesteps=3840", "size.num_evals=3"])
    env = make_env("cartpole")
    prog = program(cfg, env, None, 1)
    compiled = compile_all([prog], 1)[0]
    kept = []
    through = run_program(compiled, prog, on_stop=kept.append)
    assert through.evals_done == 3 and not kept

    def killed(*snapshots):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_program(compiled._replace(evaluate=killed), prog, time_budget_s=1e-9, on_stop=kept.append)
    (stopped,) = kept
    assert stopped.evals_done == 1 and stopped.train_seconds > 0
    partial.save(tmp_path / "p", "cartpole", stopped)
    assert partial.rest_seconds(tmp_path / "p", 3) == pytest.approx(1.5 * stopped.train_seconds * 2)  # 2 chunks to go
    assert partial.rest_seconds(tmp_path / "none", 3) is None
    saved = partial.load(tmp_path / "p", compiled)
    assert (saved.evals_done, saved.train_seconds) == (1, stopped.train_seconds)
    continued = run_program(compiled, prog, start=saved)
    assert (continued.evals_done, continued.evals_before) == (3, 1)
    for a, b in ((through.metrics, continued.metrics), (jax.device_get(through.states), jax.device_get(continued.states))):
        jax.tree.map(np.testing.assert_array_equal, a, b)
    unevaluated, finished = [], []
    stopped_only = run_program(compiled, prog, time_budget_s=1e-9, on_stop=unevaluated.append, evaluate_stopped=False)
    assert stopped_only.metrics is None and stopped_only.evals_done == 1 and [k.evals_done for k in unevaluated] == [1]
    kept_through = run_program(compiled, prog, on_stop=finished.append, evaluate_stopped=False)
    assert [k.evals_done for k in finished] == [3]  # saved before its evaluation, which the command may not outlast
    jax.tree.map(np.testing.assert_array_equal, through.metrics, kept_through.metrics)
    partial.save(tmp_path / "done", "cartpole", finished[0])
    evaluated_only = run_program(compiled, prog, start=partial.load(tmp_path / "done", compiled))
    assert (evaluated_only.evals_done, evaluated_only.evals_before) == (3, 3)
    jax.tree.map(np.testing.assert_array_equal, through.metrics, evaluated_only.metrics)
    two_seeds = program(cfg, env, None, 2)
    messages = []
    assert partial.load(tmp_path / "p", compile_all([two_seeds], 1)[0], messages.append) is None
    assert len(messages) == 1 and "not continued, trained from the start (checkpoint" in messages[0], messages


def test_a_command_that_another_continues_keeps_its_stopped_programs_unevaluated(tmp_path, capsys):
    """`evaluate_stopped=0`: a program the time budget stops is saved, not evaluated, and no file
    is written for it; the next sweep (default options) continues it and writes the whole curve."""
    args = ["study=weighting", "variants=rl", "env=cartpole", "seeds=2", f"out={tmp_path}", "noise_ratio=0.2", POLICIES]
    trainer = ["--", "size=tiny", "num_timesteps=2560", "size.num_evals=2", "size.episode_length=200"]
    group = tmp_path / "cartpole_ppo_nr0.2"
    assert sweep_main(args + ["evaluate_stopped=0", "time_budget_s=1e-9"] + trainer) == 0
    out = capsys.readouterr().out
    assert "cartpole_ppo_nr0.2/rl: stopped by its training budget (1e-09 s) after 1 of 2 evaluations, kept in " in out, out
    assert "not evaluated (evaluate_stopped=0)" in out and "evaluating its" not in out, out
    assert not result_files(group) and len(list((group / ".partial").iterdir())) == 1
    assert sweep_main(args + trainer) == 0
    out = capsys.readouterr().out
    assert "cartpole_ppo_nr0.2/rl: continues after evaluation 1 of 2" in out and "[2/2]" in out, out
    result = json.loads((group / "rl.json").read_text())
    assert not result["stopped_early"] and (result["evals_done"], result["evals_before"]) == (2, 1)
    assert not list((group / ".partial").iterdir())


def test_program_budget_gives_each_program_what_is_left_of_the_deadline():
    """Hand-computed: 300 s left, 60 s kept back for the evaluation -> 240 s of training; capped
    by time_budget_s; 119 s left (< 2 x 60) -> not started, unless a continued program needs no
    more than the 59 s after the reserve; no deadline -> time_budget_s as given."""
    assert program_budget(None, 1300.0, 1000.0, 60.0) == (True, 240.0)
    assert program_budget(25.0, 1300.0, 1000.0, 60.0) == (True, 25.0)
    assert program_budget(None, 1120.0, 1000.0, 60.0) == (True, 60.0)
    assert program_budget(None, 1119.0, 1000.0, 60.0) == (False, 0.0)
    assert program_budget(None, 1119.0, 1000.0, 60.0, rest_s=59.0) == (True, 59.0)
    assert program_budget(None, 1119.0, 1000.0, 60.0, rest_s=59.5) == (False, 0.0)
    assert program_budget(7.0, None, 1000.0, 60.0) == (True, 7.0) and program_budget(None, None, 0.0, 60.0) == (True, None)


def test_eval_reserve_is_the_configured_one_until_an_evaluation_is_measured():
    """Hand-computed: nothing measured -> the configured 180 s; one 3-run evaluation of 30 s ->
    2 x 30 + 10 = 70 s for a 3-run program, and for a 6-run one 2 x 30 x 6/3 + 10 = 130 s (never
    scaled down: a 1-run program keeps 70 s); the slowest measurement counts (45 s -> 100 s), also
    above the configured reserve (200 s -> 410 s)."""
    assert eval_reserve(180.0, [], 3) == 180.0
    assert eval_reserve(180.0, [(3, 30.0)], 3) == 70.0
    assert eval_reserve(180.0, [(3, 30.0)], 6) == 130.0
    assert eval_reserve(180.0, [(3, 30.0)], 1) == 70.0
    assert eval_reserve(180.0, [(3, 30.0), (3, 45.0)], 3) == 100.0
    assert eval_reserve(180.0, [(6, 200.0)], 6) == 410.0


def test_a_sweep_that_trains_while_it_compiles_writes_what_one_that_waits_does(tmp_path, capsys):
    """As on a GPU (`train_while_compiling=1`, `programs.overlap_compiles`), IL's program trains while RL's functions and
    its own evaluation still compile: both results are written, each with the curves and final
    returns of the same sweep in the CPU's order (all compiled first), and its compile time."""
    args = ["study=table", "variants=il,rl", "env=cartpole", "seeds=1", "noise_ratio=0.2", POLICIES]
    trainer = ["--", "size=tiny", "num_timesteps=2560", "size.num_evals=2", "size.episode_length=200"]
    assert sweep_main(args + [f"out={tmp_path / 'waits'}"] + trainer) == 0
    assert sweep_main(args + [f"out={tmp_path / 'overlaps'}", "train_while_compiling=1"] + trainer) == 0
    out = capsys.readouterr().out
    assert out.count("its init, chunk and evaluate had compiled") == 4, out
    assert out.count(" s after the compiles began\n") == 8 and "cartpole_ppo_nr0.2/rl: trains from " in out, out
    for name in ("il", "rl"):
        waits, overlaps = (json.loads((tmp_path / d / "cartpole_ppo_nr0.2" / f"{name}.json").read_text()) for d in ("waits", "overlaps"))
        assert not overlaps["stopped_early"] and overlaps["compile_seconds"] > 0 and 0 < overlaps["seconds"]
        np.testing.assert_array_equal(overlaps["eval_return"], waits["eval_return"])


def test_processes_that_need_the_same_regenerated_set_generate_it_once(tmp_path):
    """A study's cells side by side need the same noise-ratio sets: the first to come generates
    a set (and removes its lock file), one that comes while the lock is held waits and then loads
    what was written instead of compiling the same rollouts, and removes the lock file too (the
    device's results kept one beside each set a waiting process had loaded)."""
    cfg = SweepConfig(env="cartpole", policies=POLICIES.split("=", 1)[1])
    env = make_env("cartpole")
    first, second = [], []
    (tmp_path / "a").mkdir()
    made = demo_set(cfg, 0.2, env, None, tmp_path / "a", 200, first.append)
    path = tmp_path / "a" / "demos_nr0.2_seed0.npz"
    assert path.exists() and not path.with_suffix(".lock").exists()
    assert len(first) == 1 and first[0].startswith("a: demos_nr0.2_seed0.npz generated in "), first

    other = tmp_path / "b"
    other.mkdir()
    result = {}
    with open(other / "demos_nr0.2_seed0.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another process generating it
        waiter = threading.Thread(target=lambda: result.update(demos=demo_set(cfg, 0.2, env, None, other, 200, second.append)))
        waiter.start()
        deadline = time.time() + 60
        while not second and time.time() < deadline:
            time.sleep(0.05)
        assert second == ["b: waiting for another process to write or load demos_nr0.2_seed0.npz"]
        shutil.copy(path, other / path.name)  # what the other process writes
    waiter.join(60)
    assert second == ["b: waiting for another process to write or load demos_nr0.2_seed0.npz"]  # loaded, not generated
    np.testing.assert_array_equal(result["demos"].observations, made.observations)
    assert not (other / "demos_nr0.2_seed0.lock").exists()
    demo_set(cfg, 0.2, env, None, other, 200, second.append)  # a later process opens (makes) a lock and loads
    assert len(second) == 1 and not (other / "demos_nr0.2_seed0.lock").exists()


def test_processes_side_by_side_generate_different_sets_at_once(tmp_path):
    """While another process generates the first set a sweep needs, the sweep generates the
    second instead of queueing, then waits for the first and loads it; the sets come back by
    group name."""
    cfg = SweepConfig(env="cartpole", policies=POLICIES.split("=", 1)[1])
    env, log, result = make_env("cartpole"), [], {}
    groups = [Group(name, tmp_path / name, ratio) for name, ratio in (("a", 0.2), ("b", 0.6))]
    for g in groups:
        g.dir.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    first = demo_set(cfg, 0.2, env, None, elsewhere, 200, lambda line: None)  # what the other process writes
    with open(tmp_path / "a" / "demos_nr0.2_seed0.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # the other process, generating a's set
        worker = threading.Thread(target=lambda: result.update(sets=demo_sets(cfg, groups, env, None, 200, log.append)))
        worker.start()
        deadline = time.time() + 120
        while len(log) < 2 and time.time() < deadline:
            time.sleep(0.05)
        assert log[0].startswith("b: demos_nr0.6_seed0.npz generated in ") and log[1:] == ["a: waiting for another process to write or load demos_nr0.2_seed0.npz"], log
        shutil.copy(elsewhere / "demos_nr0.2_seed0.npz", tmp_path / "a")
    worker.join(60)
    assert len(log) == 2, log  # a's set loaded, not generated
    a, b = result["sets"]["a"], result["sets"]["b"]
    np.testing.assert_array_equal(a.observations, first.observations)
    assert (a.meta["noise_ratio"], b.meta["noise_ratio"]) == (0.2, 0.6)


def test_a_regenerated_set_keeps_its_first_record_and_says_when_it_differs(tmp_path):
    """A regenerated set gets a record beside it (what is committed in its place: .gitignore);
    regenerated again, where the set file is gone as in a clone of the results, it is the same on
    this device and the record stays; one that differs from the record is told, naming where the
    recorded set was made and with which jax, and the record (what the earlier results trained on)
    is kept."""
    cfg = SweepConfig(env="cartpole", policies=POLICIES.split("=", 1)[1])
    env, log = make_env("cartpole"), []
    made = demo_set(cfg, 0.2, env, None, tmp_path, 200, log.append)
    path, record_path = tmp_path / "demos_nr0.2_seed0.npz", tmp_path / "demos_nr0.2_seed0.json"
    record = json.loads(record_path.read_text())
    assert record["digest"] == digest(made) and record["noisy"] == made.noisy.tolist() and record["noise_ratio"] == 0.2
    assert (record["file"], record["bytes"], record["generated_on"]) == (path.name, path.stat().st_size, jax.devices()[0].device_kind)
    assert (record["jax"], record["xla_flags"]) == (jax.__version__, os.environ.get("XLA_FLAGS", ""))
    np.testing.assert_allclose(record["trajectory_returns"], made.returns(), rtol=1e-6)

    path.unlink()
    log.clear()
    again = demo_set(cfg, 0.2, env, None, tmp_path, 200, log.append)
    assert digest(again) == record["digest"] and len(log) == 1 and "generated in" in log[0], log
    assert json.loads(record_path.read_text()) == record

    record_path.write_text(json.dumps(dict(record, digest="0" * 64, generated_on="NVIDIA H100 80GB HBM3", jax="0.10.2")))
    path.unlink()
    log.clear()
    demo_set(cfg, 0.2, env, None, tmp_path, 200, log.append)
    assert log[1].startswith(f"{tmp_path.name}: warning: demos_nr0.2_seed0.npz regenerated on {record['generated_on']} with jax {jax.__version__} differs ")
    assert "(made on NVIDIA H100 80GB HBM3 with jax 0.10.2)" in log[1], log
    assert json.loads(record_path.read_text())["digest"] == "0" * 64


def test_stopped_results_evaluations_count_for_the_reserve_on_their_device_only():
    """(runs, seconds) per stopped result measured on this kind of device: 2 sets x 3 seeds in
    40 s, 1 x 3 in 25 s; a finished one, the H200's and one without timings are left out."""
    h100 = dict(device="NVIDIA H100 80GB HBM3", stopped_early=True)
    results = [
        dict(h100, sets_in_program=2, seeds=[0, 1, 2], eval_seconds=40.0),
        dict(h100, sets_in_program=1, seeds=[0, 1, 2], eval_seconds=25.0),
        dict(h100, sets_in_program=1, seeds=[0, 1, 2], eval_seconds=300.0, stopped_early=False),
        dict(h100, device="NVIDIA H200", sets_in_program=1, seeds=[0, 1, 2], eval_seconds=99.0),
        dict(h100, sets_in_program=1, seeds=[0]),
    ]
    assert earlier_evaluations(results, "NVIDIA H100 80GB HBM3") == [(6, 40.0), (3, 25.0)]
    assert earlier_evaluations(results, "cpu") == []


def test_il_runs_first_so_that_a_deadline_cannot_leave_it_out():
    """The table's programs in the study's order but IL's first (IL trains in seconds); the rest
    keep their order, the runs inside each program theirs."""
    variants = resolved_variants("hopper", "trpo", ["size=tiny"], STUDIES["table"])
    programs = [[(name, "group")] for name in STUDIES["table"]]
    assert [runs[0][0] for runs in rollouts_last(programs, variants)] == ["il", "rl", "lfnd_now", "lba", "pofd", "lfnd"]
    merged = [[("lfnd_now", "a"), ("lfnd", "a")], [("il", "a"), ("il", "b")]]
    assert rollouts_last(merged, variants) == merged[::-1]


def test_sweep_and_report_at_toy_size(tmp_path, capsys):
    """Three weighting-study variants, 2 seeds vmapped, on a demo set regenerated at noise ratio
    0.2 from the shipped pendulum policies on the cartpole: a deadline too close to start them
    starts none; a time budget stops every program after its first chunk, and the report marks
    those runs; with their evaluations measured at 1,000 s, a deadline of 100 s starts none (the
    reserve is what the stopped programs' evaluations took); the rerun continues them from their
    saved states (`experiments.partial`), with a progress line per evaluation; the two LfND
    weightings train in one program, and each one's curves are a single-config `make_train_fn` run's; a rerun skips what is done, and one with
    other seeds or overrides is refused, naming the file; the report has both tables and the
    figure."""
    args = ["study=weighting", "variants=rl,linear10,log", "env=cartpole", "seeds=2", f"out={tmp_path}", "noise_ratio=0.2", POLICIES]
    trainer = ["--", "size=tiny", "num_timesteps=2560", "size.num_evals=2", "size.episode_length=200"]
    group = tmp_path / "cartpole_ppo_nr0.2"
    assert sweep_main(args + ["deadline_s=1"] + trainer) == 0
    out = capsys.readouterr().out
    assert out.count("not started") == 2 and "cartpole_ppo_nr0.2/linear10+log: not started" in out, out
    assert out.count("(less than 2 x 60 s kept back for its evaluation, eval_reserve_s)") == 2, out
    assert not result_files(group)
    assert sweep_main(args + ["time_budget_s=1e-9"] + trainer) == 0
    out = capsys.readouterr().out
    assert out.count("stopped by its training budget (1e-09 s) after 1 of 2 evaluations") == 3, out
    assert out.count(" s after the compiles began, at most 1e-09 s of it") == 2, out
    stopped = json.loads((group / "log.json").read_text())
    assert stopped["stopped_early"] and (stopped["evals_done"], stopped["num_evals"]) == (1, 2)
    assert np.asarray(stopped["eval_return"]).shape == (2, 1) and stopped["env_steps"] == [1280]
    assert "cartpole_ppo_nr0.2/log 1,280 (1 of 2 evaluations)" in report(tmp_path)
    assert len(list((group / ".partial").iterdir())) == 2  # the two programs' states, for the rerun
    for name in ("linear10", "log"):  # as if their 4-run evaluation had taken 1,000 s
        path = group / f"{name}.json"
        path.write_text(json.dumps(dict(json.loads(path.read_text()), eval_seconds=1000.0)))
    assert sweep_main(args + ["deadline_s=100"] + trainer) == 0
    out = capsys.readouterr().out
    assert out.count("(less than 2 x 2010 s kept back for its evaluation, measured, nor the ") == 2, out  # ... s of training it still needs
    assert sweep_main(args + trainer) == 0
    out = capsys.readouterr().out
    assert out.count("stopped early before (1 of 2 evaluations)") == 3, out
    assert out.count("continues after evaluation 1 of 2") == 2 and "[1/2]" not in out, out
    assert "compiling 2 program(s)" in out and out.count("its init, chunk and evaluate had compiled") == 2, out
    rl_compile = json.loads((group / "rl.json").read_text())["compile_seconds"]
    assert rl_compile > 0 and f"cartpole_ppo_nr0.2/rl: its init, chunk and evaluate had compiled {rl_compile:.1f} s after" in out, out
    assert not list((group / ".partial").iterdir())
    assert "cartpole_ppo_nr0.2/linear10+log: [2/2] 2,560 steps per run |" in out and "SPS over 4 runs" in out, out
    assert "cartpole_ppo_nr0.2/linear10+log: evaluating its 2 snapshot(s) x 4 run(s) in one call (" in out, out
    demos = load_demos(group / "demos_nr0.2_seed0.npz")
    assert demos.num_trajectories == 10 and demos.noisy.sum() == 2
    result = json.loads((group / "linear10.json").read_text())
    assert np.asarray(result["eval_return"]).shape == (2, 2) and len(result["env_steps"]) == 2
    assert not result["stopped_early"] and result["sps"] > 0
    assert np.asarray(result["demo_auroc"]).shape == (2, 2)
    assert result["overrides"][-3:] == ["method=lfnd", "method.weighting=linear", "method.delta=10"]
    log = json.loads((group / "log.json").read_text())
    assert (log["variants_in_program"], log["sets_in_program"]) == (["linear10", "log"], 2)
    assert "demo_auroc" not in json.loads((group / "rl.json").read_text())
    cfg, _ = resolved(["env=cartpole", "algo=ppo", *trainer[1:], *STUDIES["weighting"]["log"]])
    _, single = jax.device_get(jax.jit(make_train_fn(cfg, make_env("cartpole"), demos))(jax.random.key(1)))
    np.testing.assert_allclose(log["eval_return"][1], single["eval"]["eval_return"], rtol=1e-3, atol=1e-2)
    np.testing.assert_allclose(log["demo_weight_mean"][1], single["iteration"]["demo_weight_mean"].reshape(2, -1).mean(axis=1), rtol=1e-3)
    capsys.readouterr()
    assert sweep_main(args + trainer) == 0
    assert capsys.readouterr().out.count("done before, skipped") == 3
    assert sweep_main(args + ["seeds=3"] + trainer) == 2
    assert capsys.readouterr().err.startswith(f"error: {group / 'rl.json'}: the result of another run (overrides ")
    assert sweep_main(args + trainer + ["seed=1"]) == 2
    err = capsys.readouterr().err
    assert "the result of another run" in err and "'seed=1', 'method=rl'], 2 seeds)" in err, err
    text = report(tmp_path)
    assert "†" not in text
    assert "## Table 1" in text and "## Table 2" in text and "| cartpole_ppo_nr0.2 |" in text
    assert (tmp_path / "cartpole_ppo_nr0.2.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ('{"env": "walker2d", "evals": []}', "not an experiments.sweep result (no variant, eval_return, env_steps, seeds)"),
        ("{not json", "unreadable (Expecting property name"),
    ],
)
def test_report_names_a_file_that_is_not_a_sweep_result(tmp_path, capsys, content, message):
    """A stray JSON in a group folder (a trainer's summary.json, a broken file) is one error line
    naming it, exit 2, not a KeyError trace."""
    (tmp_path / "walker2d_ppo").mkdir()
    (tmp_path / "walker2d_ppo" / "summary.json").write_text(content)
    assert report_main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {tmp_path / 'walker2d_ppo' / 'summary.json'}: {message}") and err.count("\n") == 1


def test_report_sets_the_papers_cell_beside_ours(tmp_path):
    """A group named as one of the paper's cells gets the paper's Tables 1-2 figures (transcribed
    from its LaTeX) beside ours, with each table's leader among the variants run; a group that is
    not one (a noise ratio's) gets none."""
    for group, variants in (("walker2d_trpo", {"rl": [[100.0, 300.0], [200.0, 600.0]], "lfnd": [[50.0, 700.0], [50.0, 100.0]]}),
                            ("walker2d_trpo_nr0.5", {"rl": [[1.0, 2.0]]})):
        (tmp_path / group).mkdir()
        for variant, curves in variants.items():
            result = dict(variant=variant, eval_return=curves, env_steps=[10, 20], seeds=list(range(len(curves))), device="cpu",
                          git="abc1234", demo_return_mean=500.0, evals_done=2, num_evals=2, stopped_early=False)
            (tmp_path / group / f"{variant}.json").write_text(json.dumps(result))
    text = report(tmp_path)
    beside = text[text.index("## Beside the paper's Tables 1-2"):]
    # ours: rl curve means 200, 400 -> 300.0 ± 100.0, maxes 300, 600 -> 450.0 ± 150.0; lfnd 375, 75 -> 225.0 ± 150.0, max 700, 100 -> 400.0 ± 300.0
    assert "| rl | 1153.15 ± 17.25 | 300.0 ± 100.0 | 2614.80 ± 32.42 | 450.0 ± 150.0 |" in beside, beside
    assert "| lfnd | 2139.25 ± 20.53 | 225.0 ± 150.0 | 3106.40 ± 27.44 | 400.0 ± 300.0 |" in beside, beside
    assert "Leader among the 2 variants run: Table 1 (mean): paper lfnd, ours rl; Table 2 (max): paper lfnd, ours rl." in beside
    assert "nr0.5" not in beside


def write_result(path: Path, variant: str, curves: list, **extra) -> None:
    """A hand-made `experiments.sweep` variant file (curves: [seed][evaluation])."""
    path.mkdir(parents=True, exist_ok=True)
    result = dict(variant=variant, eval_return=curves, env_steps=[10 * (e + 1) for e in range(len(curves[0]))], seeds=list(range(len(curves))),
                  device="cpu", git="abc1234", demo_return_mean=500.0, evals_done=len(curves[0]), num_evals=2, stopped_early=False, **extra)
    (path / f"{variant}.json").write_text(json.dumps(result))


def test_tables_gather_each_cell_from_the_folders_its_manifest_lists(tmp_path, capsys):
    """`experiments.tables`: a cell's methods from two folders in one row, in the table's column
    order, and in one figure; a method not run is –; LfND's rank per table, in the paper (among the methods run)
    and in ours, with ties told; the file and card of every result; a method in two of a cell's
    folders, a result of another cell, a missing folder are errors naming them (exit 2)."""
    write_result(tmp_path / "a/walker2d_trpo", "rl", [[100.0, 300.0], [200.0, 600.0]], env="walker2d", algo="trpo")
    write_result(tmp_path / "b/walker2d_trpo", "lfnd", [[50.0, 700.0], [50.0, 100.0]], env="walker2d", algo="trpo")
    write_result(tmp_path / "c/inverted_pendulum_ppo", "lfnd", [[1000.0, 1000.0]])
    write_result(tmp_path / "c/inverted_pendulum_ppo", "rl", [[500.0, 1000.0]])
    manifest = tmp_path / "tables.json"
    manifest.write_text(json.dumps({"walker2d_trpo": ["a/walker2d_trpo", "b/walker2d_trpo"], "inverted_pendulum_ppo": ["c/inverted_pendulum_ppo"]}))
    assert tables_main([str(tmp_path)]) == 0
    text = (tmp_path / "tables.md").read_text()
    assert text == capsys.readouterr().out.rstrip("\n") + "\n"
    assert text.startswith("# The paper's Tables 1-2: our cells (0 of 2 with all of the paper's methods)")
    # walker2d: rl curve means 200, 400 -> 300.0 ± 100.0; lfnd 375, 75 -> 225.0 ± 150.0; maxes 450.0 ± 150.0, 400.0 ± 300.0
    assert "| env, algo | rl | lfnd |" in text and "| walker2d_trpo | **300.0 ± 100.0** | 225.0 ± 150.0 |" in text, text
    assert "| inverted_pendulum_ppo | 750.0 ± 0.0 | **1000.0 ± 0.0** |" in text, text
    # the paper: LfND first on both walker2d × TRPO tables; on inverted_pendulum × PPO below PPO (881.34 > 864.85, 994.80 > 962.20)
    assert "| walker2d_trpo | 2 | 1 of 2 | 2 of 2 | 1 of 2 | 2 of 2 |" in text, text
    assert "| inverted_pendulum_ppo | 2 | 2 of 2 | 1 of 2 | 2 of 2 | 1 of 2, level with 1 |" in text, text
    assert "LfND alone first among the methods run: Table 1 in 1 of 2 cells in the paper, 1 in ours; Table 2 in 1 in the paper, 0 in ours." in text
    assert "| walker2d_trpo | lfnd | `b/walker2d_trpo/lfnd.json` | cpu | abc1234 | 2 | 20 |" in text, text
    assert sorted(f.name for f in (tmp_path / "tables").iterdir()) == ["inverted_pendulum_ppo.png", "walker2d_trpo.png"]
    assert (tmp_path / "tables" / "walker2d_trpo.png").read_bytes()[:4] == b"\x89PNG"
    write_result(tmp_path / "a/walker2d_trpo", "lfnd", [[1.0, 2.0]], env="walker2d", algo="trpo")
    assert tables_main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"cell walker2d_trpo: lfnd is in both {tmp_path / 'a/walker2d_trpo/lfnd.json'} and {tmp_path / 'b/walker2d_trpo/lfnd.json'}; list only one" in err, err
    (tmp_path / "a/walker2d_trpo/lfnd.json").unlink()
    write_result(tmp_path / "b/walker2d_trpo", "il", [[1.0, 2.0]], env="hopper", algo="trpo")
    assert tables_main([str(tmp_path)]) == 2
    assert f"error: {tmp_path / 'b/walker2d_trpo/il.json'}: a result of hopper_trpo, listed for cell walker2d_trpo" in capsys.readouterr().err
    manifest.write_text(json.dumps({"walker2d_trpo": ["nowhere"]}))
    assert tables_main([str(tmp_path)]) == 2
    assert f"cell walker2d_trpo: no folder {tmp_path / 'nowhere'}" in capsys.readouterr().err


def test_the_committed_tables_are_those_their_manifest_gives():
    """`experiments/results/tables.md` is what `experiments.tables` makes of the committed results
    now: a result or manifest changed without rerunning it fails here."""
    results = ROOT / "experiments" / "results"
    assert render_tables(results) == (results / "tables.md").read_text()


def test_noise_identification_gives_lfnds_own_settings_to_lfnd_alone():
    """`method.weighting`, `method.delta`, `method.bootstrap_truncated` are LfND's: IL, which
    reads none of them, trains without them instead of refusing them; a key both read goes to both."""
    overrides = ["size=tiny", "method.weighting=log", "method.bootstrap_truncated=true", "method.demo_fits_scale=false"]
    runs = checked_runs(NoiseIdConfig(env="cartpole", algo="ppo"), overrides)
    lfnd, il = runs["lfnd"].train_cfg.method, runs["il"].train_cfg.method
    assert (lfnd.name, lfnd.weighting, lfnd.bootstrap_truncated, lfnd.demo_fits_scale) == ("lfnd", "log", True, False)
    assert (il.name, il.demo_fits_scale) == ("il", False)
    assert not any(o.startswith(("method.weighting", "method.bootstrap")) for o in runs["il"].overrides)


def test_noise_identification_at_toy_size(tmp_path, noisy_demos, monkeypatch, capsys):
    """LfND's averaged instance weights on a 50%-noisy cartpole set (the trainer's `demos=`) put
    the noisy trajectories' instances in the low-weight group; IL runs on each group; JSON, table
    and figure written. A rerun reads LfND's weights from `lfnd_weights.npz` instead of training
    it again (same AUROCs); a rerun with other options is refused, naming the file. Each training
    prints its progress."""
    demo_file = save_demos(noisy_demos, tmp_path / "demos.npz")
    args = ["env=cartpole", "algo=ppo", "seeds=2", "groups=2", f"out={tmp_path}"]
    trainer = ["--", "size=tiny", "num_timesteps=2560", "size.num_evals=1", f"demos={demo_file}"]
    assert noise_id_main(args + trainer) == 0
    printed = capsys.readouterr().out
    assert "LfND: [1/1] 2,560 steps per run | " in printed and "SPS over 2 runs" in printed, printed
    assert "IL on 2 weight groups: [1/1] 2,560 steps per run | " in printed and "SPS over 4 runs" in printed, printed
    assert "LfND: evaluating its 1 snapshot(s) x 2 run(s) in one call" in printed, printed
    out = tmp_path / "cartpole_ppo"
    result = json.loads((out / "noise_identification.json").read_text())
    groups = result["groups"]
    demos = noisy_demos
    assert sum(g["size"] for g in groups) == demos.lengths.sum()
    assert groups[0]["mean_weight"] <= groups[1]["mean_weight"]
    assert groups[0]["noisy_fraction"] > groups[1]["noisy_fraction"]
    assert len(result["auroc"]) == 2 and all(0.0 <= a <= 1.0 for a in result["auroc"])
    assert all(len(g["il_final"]) == 2 for g in groups)
    assert "| 1 |" in (out / "noise_identification.md").read_text()
    assert (out / "noise_identification.png").read_bytes()[:4] == b"\x89PNG"

    def no_training(*args, **kwargs):
        raise AssertionError("LfND trained again")

    monkeypatch.setattr("experiments.weight_groups.train_seeds", no_training)
    assert noise_id_main(args + trainer) == 0
    assert "LfND's weights read from" in capsys.readouterr().out
    again = json.loads((out / "noise_identification.json").read_text())
    assert again["auroc"] == result["auroc"] and again["lfnd_final_return"] == result["lfnd_final_return"]
    assert again["env_steps"] == result["env_steps"] and again["lfnd_git"] == result["lfnd_git"] == result["git"]
    assert noise_id_main(["seeds=3"] + args[:2] + args[3:] + trainer) == 2
    assert capsys.readouterr().err.startswith(f"error: {out / 'lfnd_weights.npz'}: LfND weights of another run")

    # whole-trajectory groups beside the instance ones, from the same weights: IL trains, LfND does not
    assert noise_id_main(args + ["group_by=trajectory"] + trainer) == 0
    assert "IL on 2 weight groups of whole trajectories: [1/1]" in capsys.readouterr().out
    by_traj = json.loads((out / "noise_identification_by_trajectory.json").read_text())
    assert by_traj["group_by"] == "trajectory" and by_traj["auroc"] == result["auroc"]
    assert sorted(t for g in by_traj["groups"] for t in g["trajectories"]) == list(range(demos.num_trajectories))
    assert [g["size"] for g in by_traj["groups"]] == [int(demos.lengths[g["trajectories"]].sum()) for g in by_traj["groups"]]
    assert by_traj["groups"][0]["mean_weight"] <= by_traj["groups"][1]["mean_weight"]
    assert "whole trajectories" in (out / "noise_identification_by_trajectory.md").read_text()
    assert json.loads((out / "noise_identification.json").read_text()) == again  # the instance groups' result is kept
    assert noise_id_main([a for a in args if a != "groups=2"] + ["groups=3", "group_by=trajectory"] + trainer) == 2
    assert "group_by=trajectory: groups=3 must divide the set's 8 trajectories (e.g. 2, 4, 8)" in capsys.readouterr().err


@pytest.mark.parametrize("flags, what", [(None, "no `noisy` flags"), (False, "0 noisy of its 4 trajectories")])
def test_noise_identification_refuses_a_set_without_both_kinds_of_trajectory(tmp_path, clean_demos, monkeypatch, capsys, flags, what):
    """A set without flags, or all clean, has nothing to tell apart (its AUROC and noisy-return
    mean are undefined): one line naming the set, before LfND trains."""

    def no_training(*args, **kwargs):
        raise AssertionError("LfND trained")

    monkeypatch.setattr("experiments.weight_groups.train_seeds", no_training)
    d = clean_demos
    demos = Demonstrations.from_arrays(d.observations, d.actions, d.rewards, lengths=d.lengths, noisy=None if flags is None else [flags] * d.num_trajectories)
    demo_file = save_demos(demos, tmp_path / "clean.npz")
    args = ["env=cartpole", "algo=ppo", "seeds=1", "groups=2", f"out={tmp_path}", "--", "size=tiny", f"demos={demo_file}"]
    assert noise_id_main(args) == 2
    err = capsys.readouterr().err
    assert err == f"error: the demo set '{demo_file}' has {what}: the study needs clean and noisy trajectories to tell apart\n", err


def test_trajectory_groups_keep_whole_trajectories_in_weight_order():
    """Trajectories sorted by their instances' mean weight (hand values), two per group, each
    group's instances, flags and sizes those of its trajectories."""
    lengths = np.array([2, 3, 1, 2])
    obs = np.zeros((4, 3, 1), np.float32)
    obs[:, :, 0] = np.arange(4)[:, None]  # each state names its trajectory
    demos = Demonstrations.from_arrays(obs, np.zeros((4, 3, 1), np.float32), np.zeros((4, 3), np.float32), lengths=lengths, noisy=np.array([False, True, False, True]))
    traj_index = np.repeat(np.arange(4), lengths)
    weights = np.array([4.0, 6.0, 0.0, 1.0, 2.0, 9.0, 3.0, 2.0])  # trajectory means 5, 1, 9, 2.5
    low, high = trajectory_groups(demos, weights, traj_index, 2)
    assert (low.meta["trajectories"], high.meta["trajectories"]) == ([1, 3], [0, 2])
    assert (low.meta["size"], high.meta["size"]) == (5, 3)
    np.testing.assert_allclose((low.meta["mean_weight"], high.meta["mean_weight"]), ((0 + 1 + 2 + 3 + 2) / 5, (4 + 6 + 9) / 3))
    assert (low.meta["noisy_fraction"], high.meta["noisy_fraction"]) == (1.0, 0.0)
    np.testing.assert_array_equal(low.observations[:, 0, 0], [1, 3])
    assert low.observations.shape == high.observations.shape


def test_instance_groups_share_one_shape():
    """The weight-sorted groups hold every instance once and are packed to one shape (one IL program)."""
    demos = load_demos("inverted_pendulum")
    weights = np.random.default_rng(0).normal(size=int(demos.lengths.sum()))
    groups = instance_groups(demos, weights, 3, 1000)
    assert len({g.observations.shape for g in groups}) == 1 and all((g.lengths >= 1).all() for g in groups)
    assert [g.meta["size"] for g in groups] == [int(g.lengths.sum()) for g in groups]
    valid = np.arange(1000)[None, :] < demos.lengths[:, None]
    order = np.argsort(weights, kind="stable")
    packed = np.concatenate([g.observations[np.arange(g.observations.shape[1])[None, :] < g.lengths[:, None]] for g in groups])
    np.testing.assert_array_equal(packed, demos.observations[valid][order])


def test_noise_ratio_study_at_toy_size(tmp_path, capsys):
    """Two noise ratios of sets regenerated from the shipped pendulum policies on the cartpole,
    rl vs lfnd, 2 seeds: one group per ratio and the improvement table. LfND
    trains both ratios' sets in one program (rl, without demos, once for both); its curve at a
    ratio is a single-set `make_train_fn` run's; each result names its set's digest, as the set's
    record does; a rerun skips every variant and, with the sets gone, regenerates none."""
    args = ["env=cartpole", "algo=ppo", "ratios=0.2,0.8", "variants=rl,lfnd", "seeds=2", f"out={tmp_path}", POLICIES]
    trainer = ["--", "size=tiny", "num_timesteps=2560", "size.num_evals=2", "size.episode_length=200"]
    assert noise_ratio_main(args + trainer) == 0
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_dir()) == ["cartpole_ppo_nr0.2", "cartpole_ppo_nr0.8"]
    result = json.loads((tmp_path / "cartpole_ppo_noise_ratio.json").read_text())
    assert result["ratios"] == [0.2, 0.8] and list(result["improvement"]) == ["rl"]
    group = lambda r: {v: json.loads((tmp_path / f"cartpole_ppo_nr{r}" / f"{v}.json").read_text()) for v in ("rl", "lfnd")}
    for ratio, value in zip((0.2, 0.8), result["improvement"]["rl"]):
        g = group(ratio)
        expected = np.mean(np.mean(g["lfnd"]["eval_return"], axis=1)) / np.mean(np.mean(g["rl"]["eval_return"], axis=1))
        assert np.isclose(value, expected)
        assert (g["lfnd"]["sets_in_program"], g["rl"]["sets_in_program"], g["lfnd"]["noise_ratio"]) == (2, 1, ratio)
        record = json.loads((tmp_path / f"cartpole_ppo_nr{ratio}" / f"demos_nr{ratio}_seed0.json").read_text())
        assert g["lfnd"]["demo_digest"] == g["rl"]["demo_digest"] == record["digest"]  # the record is not read as a result
    assert group(0.2)["rl"]["eval_return"] == group(0.8)["rl"]["eval_return"]

    # seed 1 at ratio 0.8 from the two-ratio program = a single-set run of that seed
    demos = load_demos(tmp_path / "cartpole_ppo_nr0.8" / "demos_nr0.8_seed0.npz")
    cfg, sched = resolved(["env=cartpole", "algo=ppo", *trainer[1:], *STUDIES["table"]["lfnd"]])
    env = make_env("cartpole")
    _, single = jax.device_get(jax.jit(make_train_fn(cfg, env, demos))(jax.random.key(1)))
    lfnd = group(0.8)["lfnd"]
    np.testing.assert_allclose(lfnd["eval_return"][1], single["eval"]["eval_return"], rtol=1e-5)
    for k in ("demo_weight_mean", "demo_auroc"):
        per_eval = np.nanmean(single["iteration"][k].reshape(sched.num_evals, -1), axis=1)
        np.testing.assert_allclose(lfnd[k][1], per_eval, rtol=1e-5, err_msg=k)

    capsys.readouterr()
    sets = sorted(tmp_path.glob("*/demos_nr*.npz"))
    for path in sets:  # as in a clone of committed results (.gitignore): only the records are there
        path.unlink()
    assert noise_ratio_main(args + trainer) == 0
    out = capsys.readouterr().out
    assert out.count("done before, skipped") == 4 and "generated in" not in out and len(sets) == 2, out
    assert not any(path.exists() for path in sets)  # nothing to train, so no set regenerated
    # a piece of the study without lfnd (as a process beside LfND's trains it) compares from every file in out
    assert noise_ratio_main([a for a in args if not a.startswith("variants=")] + ["variants=rl"] + trainer) == 0
    assert capsys.readouterr().out.count("done before, skipped") == 2
    assert json.loads((tmp_path / "cartpole_ppo_noise_ratio.json").read_text())["improvement"] == result["improvement"]


def test_stage_fills_a_study_folder_from_the_committed_pieces_and_keeps_what_is_there(tmp_path):
    """`experiments.stage` copies every committed noise-ratio folder's groups of the env and
    algo (results, records, sets; not `.partial`, figures or other envs' groups), the earlier
    folder's file first, the table cell's `rl.json` into each group lacking one (not over a
    group's own), keeps a file already in OUT (telling when it differs), warns of a set record
    staged without its set, and names the folders it reads."""
    results, out = tmp_path / "results", tmp_path / "out"

    def put(path: str, text: str) -> None:
        (results / path).parent.mkdir(parents=True, exist_ok=True)
        (results / path).write_text(text)

    put("noise_ratio_walker2d_trpo_a/walker2d_trpo_nr0/lfnd.json", "lfnd a")
    put("noise_ratio_walker2d_trpo_a/walker2d_trpo_nr0/rl.json", "own rl")
    put("noise_ratio_walker2d_trpo_a/walker2d_trpo_nr0/demos_nr0_seed0.json", "a record whose set is not here")
    put("noise_ratio_walker2d_trpo_a/walker2d_trpo_nr0/.partial/x/state", "kept back")
    put("noise_ratio_walker2d_trpo_a/walker2d_trpo_nr0.png", "figure")
    put("noise_ratio_walker2d_trpo_b/walker2d_trpo_nr0/lfnd.json", "lfnd b")
    put("noise_ratio_walker2d_trpo_b/walker2d_trpo_nr0.3/demos_nr0.3_seed0.json", "record")
    put("noise_ratio_walker2d_trpo_b/walker2d_trpo_nr0.3/demos_nr0.3_seed0.npz", "set")
    put("noise_ratio_walker2d_trpo_b/walker2d_trpo_nr0.3/demos_nr0.3_seed0.lock", "")
    put("noise_ratio_hopper_trpo_a/hopper_trpo_nr0/lfnd.json", "other env")
    put("table_walker2d_trpo_x/walker2d_trpo/rl.json", "table rl")
    put("tables.json", json.dumps({"walker2d_trpo": ["table_walker2d_trpo_x/walker2d_trpo"]}))
    (out / "noise_ratio" / "walker2d_trpo_nr0.3").mkdir(parents=True)
    (out / "noise_ratio" / "walker2d_trpo_nr0.3" / "il.json").write_text("written on the machine")
    told = []
    staged = stage(out, [("walker2d", "trpo")], results, told.append)
    nr = out / "noise_ratio"
    assert staged == [nr / "walker2d_trpo_nr0", nr / "walker2d_trpo_nr0.3"]
    assert sorted(p.name for p in (nr / "walker2d_trpo_nr0").iterdir()) == ["demos_nr0_seed0.json", "lfnd.json", "rl.json"]
    assert (nr / "walker2d_trpo_nr0" / "lfnd.json").read_text() == "lfnd a"
    assert (nr / "walker2d_trpo_nr0" / "rl.json").read_text() == "own rl"
    group = nr / "walker2d_trpo_nr0.3"
    assert sorted(p.name for p in group.iterdir()) == ["demos_nr0.3_seed0.json", "demos_nr0.3_seed0.npz", "il.json", "rl.json"]
    assert (group / "rl.json").read_text() == "table rl" and (group / "il.json").read_text() == "written on the machine"
    kept = [line for line in told if line.startswith("kept")]
    assert kept == [f"kept {nr / 'walker2d_trpo_nr0' / 'lfnd.json'} (differs from {results / 'noise_ratio_walker2d_trpo_b' / 'walker2d_trpo_nr0' / 'lfnd.json'})"]
    assert [line.split(":")[:2] for line in told if line.startswith("warning")] == [["warning", " walker2d_trpo_nr0"]]
    before = list(told)
    told.clear()
    assert stage(out, [("walker2d", "trpo")], results, told.append) == staged and told == before  # a rerun changes nothing
    assert read_folders(results, [("walker2d", "trpo")]) == [
        results / "noise_ratio_walker2d_trpo_a", results / "noise_ratio_walker2d_trpo_b", results / "table_walker2d_trpo_x", results / "tables.json"
    ]


def test_slim_wheels_drops_what_training_never_imports_and_keeps_the_rest_byte_for_byte(tmp_path, capsys):
    """`experiments.slim_wheels` rewrites mujoco's and mujoco-mjx's wheels without `experimental/`
    and `mjx/test_data/` (members and `RECORD` lines), keeps every other member's bytes and mode
    (a native module stays executable), leaves other wheels alone and changes nothing on a second
    run; a folder that is missing, or lacks one of the two wheels, is one line, exit code 2, with
    no wheel rewritten."""
    import zipfile

    def wheel(folder: Path, name: str, files: dict[str, bytes]) -> Path:
        dist_info = name.split("-")[0] + "-3.17.0.dist-info/RECORD"
        record = "".join(f"{f},sha256=x,{len(b)}\n" for f, b in files.items()) + f"{dist_info},,\n"
        with zipfile.ZipFile(folder / name, "w") as z:
            for f, b in {**files, dist_info: record.encode()}.items():
                info = zipfile.ZipInfo(f)
                info.external_attr = (0o755 if f.endswith(".so") else 0o644) << 16
                z.writestr(info, b, zipfile.ZIP_DEFLATED)
        return folder / name

    mujoco_files = {"mujoco/__init__.py": b"core", "mujoco/libmujoco.so": b"lib", "mujoco/experimental/studio/web/app.js": b"viewer" * 99}
    mujoco = wheel(tmp_path, "mujoco-3.17.0-cp312-cp312-linux_x86_64.whl", mujoco_files)
    mjx = wheel(tmp_path, "mujoco_mjx-3.17.0-py3-none-any.whl", {"mujoco/mjx/__init__.py": b"mjx", "mujoco/mjx/test_data/humanoid.xml": b"<mujoco/>"})
    brax = wheel(tmp_path, "brax-0.14.2-py3-none-any.whl", {"brax/__init__.py": b"brax", "brax/experimental/x.py": b"kept"})
    brax_bytes = brax.read_bytes()
    assert slim_wheels_main([f"dir={tmp_path}"]) == 0
    told = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in told] == [mujoco.name, mjx.name]
    assert told[0].endswith("(1 files under mujoco/experimental/ dropped)") and told[1].endswith("(1 files under mujoco/mjx/test_data/ dropped)")
    with zipfile.ZipFile(mujoco) as z:
        assert z.namelist() == ["mujoco/__init__.py", "mujoco/libmujoco.so", "mujoco-3.17.0.dist-info/RECORD"]
        assert z.read("mujoco/libmujoco.so") == b"lib" and z.getinfo("mujoco/libmujoco.so").external_attr >> 16 == 0o755
        assert z.read("mujoco-3.17.0.dist-info/RECORD").decode().splitlines() == [
            "mujoco/__init__.py,sha256=x,4", "mujoco/libmujoco.so,sha256=x,3", "mujoco-3.17.0.dist-info/RECORD,,"
        ]
    with zipfile.ZipFile(mjx) as z:
        assert z.namelist() == ["mujoco/mjx/__init__.py", "mujoco_mjx-3.17.0.dist-info/RECORD"]
    assert brax.read_bytes() == brax_bytes
    slimmed = {w: w.read_bytes() for w in (mujoco, mjx)}
    assert slim_wheels_main([f"dir={tmp_path}"]) == 0  # a second run: nothing to drop, nothing rewritten
    assert all(line.endswith("nothing to drop") for line in capsys.readouterr().out.splitlines())
    assert all(w.read_bytes() == b for w, b in slimmed.items())
    lacking = tmp_path / "lacking"
    lacking.mkdir()
    fat = wheel(lacking, mujoco.name, mujoco_files)
    fat_bytes = fat.read_bytes()
    for args, message in [
        ([f"dir={tmp_path / 'missing'}"], f"dir=FOLDER of wheels is required ({tmp_path / 'missing'} is not a folder), e.g. dir=.whl"),
        ([f"dir={lacking}"], f"dir: {lacking} holds no mujoco_mjx-*.whl (fetch the wheels with ../shared/tools/gpu-wheels.sh)"),
    ]:
        assert slim_wheels_main(args) == 2
        assert capsys.readouterr().err == f"error: {message}\n"
    assert fat.read_bytes() == fat_bytes


def test_noise_ratio_sets_only_writes_the_sets_that_a_later_run_trains_on(tmp_path, capsys):
    """`sets_only=1`: each ratio's set and its record in the ratio's group folder, and nothing
    trained; a study run after it on those folders (another machine's, in practice) loads the
    sets instead of generating them, and trains on them (its result names the record's digest)."""
    args = ["env=cartpole", "algo=ppo", "ratios=0.2,0.8", "variants=il", "seeds=1", f"out={tmp_path}", POLICIES]
    trainer = ["--", "size=tiny", "num_timesteps=2560", "size.num_evals=2", "size.episode_length=200"]
    assert noise_ratio_main(args + ["sets_only=1"] + trainer) == 0
    out = capsys.readouterr().out
    files = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert files == [f"cartpole_ppo_nr{r}/demos_nr{r}_seed0.{ext}" for r in ("0.2", "0.8") for ext in ("json", "npz")], files
    for ratio, noisy in (("0.2", 2), ("0.8", 8)):  # round(ratio * 10) of the 10 trajectories
        path = tmp_path / f"cartpole_ppo_nr{ratio}" / f"demos_nr{ratio}_seed0.npz"
        demos = load_demos(path)
        assert f"{path}: mean return {demos.returns().mean():.1f}, {noisy} of {len(demos.noisy)} trajectories noisy" in out, out
        assert json.loads(path.with_suffix(".json").read_text())["digest"] == digest(demos)
    assert out.count("generated in") == 2
    assert noise_ratio_main(args + trainer) == 0
    out = capsys.readouterr().out
    assert "generated in" not in out, out
    for ratio in ("0.2", "0.8"):
        group = tmp_path / f"cartpole_ppo_nr{ratio}"
        record = json.loads((group / f"demos_nr{ratio}_seed0.json").read_text())
        assert json.loads((group / "il.json").read_text())["demo_digest"] == record["digest"]


def test_noise_ratio_table_marks_ratios_with_a_stopped_run(tmp_path):
    """Hand-computed: at ratio 0 LfND's curve mean 4 over rl's 2 -> 2.00; at 0.5, 2 over 2 -> 1.00,
    where rl's run was stopped early, so that cell carries a † and the table says why."""
    run = lambda curve, stopped=False: {"eval_return": [curve], "stopped_early": stopped}
    groups = {0.0: {"rl": run([1.0, 3.0]), "lfnd": run([4.0, 4.0])}, 0.5: {"rl": run([2.0], True), "lfnd": run([1.0, 3.0])}}
    assert improvement_ratios(groups) == {"rl": [2.0, 1.0]}
    assert stopped_early(groups) == {"rl": [False, True]}
    text = write_noise_ratio(comparison("cartpole", "ppo", groups), tmp_path)
    assert "| rl | 2.00 | 1.00 † |" in text and "stopped by its time budget" in text, text
    assert "No ratio has both" not in text and "‡" not in text


def test_noise_ratio_table_marks_ratios_where_a_method_trained_on_another_set(tmp_path):
    """At ratio 0.5 IL's result names another set than LfND's (a set regenerated for a rerun of
    IL alone): that cell carries a ‡ and the table says why; rl, which trains on no demos, and a
    result without a digest (older JSONs) are never marked."""
    run = lambda digest=None: {"eval_return": [[2.0]], "stopped_early": False, **({} if digest is None else {"demo_digest": digest})}
    groups = {
        0.0: {"lfnd": run("a"), "il": run("a"), "rl": run("shipped")},
        0.5: {"lfnd": run("b"), "il": run("c"), "rl": run("shipped"), "pofd": run()},
    }
    result = comparison("cartpole", "ppo", groups)
    assert result["ratios"] == [0.0, 0.5]
    assert result["other_set"] == {"rl": [False, False], "il": [False, True], "pofd": [False, False]}
    text = write_noise_ratio(result, tmp_path)
    assert "| il | 1.00 | 1.00 ‡ |" in text and "| rl | 1.00 | 1.00 |" in text and "another set than LfND's" in text, text
    assert json.loads((tmp_path / "cartpole_ppo_noise_ratio.json").read_text())["other_set"]["il"] == [False, True]


def test_noise_ratio_table_says_when_nothing_can_be_compared_yet(tmp_path):
    """Only IL ran (LfND not started before the deadline): no ratio, and the table says a rerun trains the rest."""
    groups = {0.5: {"il": {"eval_return": [[1.0]], "stopped_early": False}}}
    result = comparison("cartpole", "ppo", groups)
    assert result["improvement"] == {"il": [None]}
    text = write_noise_ratio(result, tmp_path)
    assert "| il | – |" in text and "No ratio has both LfND's run and another method's yet" in text, text
    assert (tmp_path / "cartpole_ppo_noise_ratio.png").exists()


def test_noise_ratio_from_dirs_compares_a_study_run_in_pieces(tmp_path):
    """`from_dirs`: ratios 0 and 1 in one folder, 0.5 in another (a later run, another card),
    compared into a third with nothing trained. Hand-computed: LfND's curve means 4, 6, 3 over
    IL's 2, 3, 3 -> 2.00, 2.00, 1.00; each ratio names its folder; a variant at one ratio in two
    folders, or a folder without ratio groups, is one line naming them."""
    def put(folder: Path, ratio: str, curves: dict[str, list[float]]) -> None:
        group = folder / f"cartpole_ppo_nr{ratio}"
        group.mkdir(parents=True)
        for variant, curve in curves.items():
            result = dict(variant=variant, eval_return=[curve], env_steps=[1, 2], seeds=[0], stopped_early=False)
            (group / f"{variant}.json").write_text(json.dumps(result))
        (group / f"demos_nr{ratio}_seed0.json").write_text("{}")  # a set's record: not a result

    first, later, out = tmp_path / "first", tmp_path / "later", tmp_path / "out"
    put(first, "0", {"lfnd": [4.0, 4.0], "il": [1.0, 3.0]})
    put(first, "1", {"lfnd": [3.0, 3.0], "il": [3.0, 3.0]})
    put(later, "0.5", {"lfnd": [6.0, 6.0], "il": [3.0, 3.0]})
    args = ["env=cartpole", "algo=ppo", f"out={out}"]
    assert noise_ratio_main(args + [f"from_dirs={first},{later}"]) == 0
    result = json.loads((out / "cartpole_ppo_noise_ratio.json").read_text())
    assert result["ratios"] == [0.0, 0.5, 1.0] and result["improvement"] == {"il": [2.0, 2.0, 1.0]}
    assert result["sources"] == {"0": [str(first)], "0.5": [str(later)], "1": [str(first)]}
    text = (out / "cartpole_ppo_noise_ratio.md").read_text()
    assert "| il | 2.00 | 2.00 | 1.00 |" in text and f"From: 0: {first}; 0.5: {later}; 1: {first}." in text, text

    put(later, "1", {"il": [1.0, 1.0]})
    stdout, stderr = run_main("experiments.noise_ratio", args + [f"from_dirs={first},{later}"], ROOT)
    assert stdout[0] == "2" and stderr == f"error: from_dirs: il is in both {first / 'cartpole_ppo_nr1/il.json'} and {later / 'cartpole_ppo_nr1/il.json'}: keep one\n"
    stdout, stderr = run_main("experiments.noise_ratio", args + [f"from_dirs={first},{out}"], ROOT)
    assert stdout[0] == "2" and stderr == f"error: from_dirs: {out} has no cartpole_ppo_nr<ratio>/ folder\n"


def test_make_demo_sets_script_trains_and_writes_a_set_at_toy_size(tmp_path):
    """The shell script behind the shipped sets (and the GPU acceptance runs): expert training,
    then the demos CLI on its two policies, for one env; exit status 0 and a loadable 50%-noisy set."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}", PYTHONPATH=str(ROOT))
    script = ROOT / "experiments" / "make_demo_sets.sh"
    args = [str(tmp_path), "cartpole", "--", "size=tiny", "num_timesteps=1e4", "size.num_evals=2"]
    out = subprocess.run(["bash", str(script), *args], capture_output=True, text=True, env=env, timeout=600)
    log = (tmp_path / "cartpole" / "log.txt").read_text()
    assert out.returncode == 0 and out.stdout.strip() == "cartpole: exit 0", (out.stdout, out.stderr, log)
    demos = load_demos(tmp_path / "cartpole" / "demos.npz", 4, 1, 1000)
    assert demos.num_trajectories == 10 and demos.noisy.sum() == 5
    assert demos.meta["backend"] == "jax" and demos.meta["expert"]["role"] == "expert"
    assert "wrote" in log.splitlines()[-1]


@pytest.mark.parametrize(
    "script, args, message",
    [
        ("acceptance_runs.sh", [], "usage:"),
        ("acceptance_runs.sh", ["540", "OUT", "with_expert"], "unknown third argument 'with_expert'"),
        ("acceptance_runs.sh", ["9m", "OUT"], "SECONDS must be a whole number of seconds, got '9m'"),
        ("acceptance_runs.sh", ["300", "OUT"], "SECONDS must be at least 420 for all, got 300"),
        ("acceptance_runs.sh", ["200", "OUT", "trpo"], "SECONDS must be at least 300 for trpo, got 200"),
        ("table_cells.sh", ["540", "OUT"], "usage:"),
        ("table_cells.sh", ["540", "OUT", "--", "size=gpu"], "usage:"),
        ("table_cells.sh", ["9m", "OUT", "walker2d:ppo:rl"], "SECONDS must be a whole number of seconds, got '9m'"),
        ("table_cells.sh", ["200", "OUT", "walker2d:ppo:rl"], "SECONDS must be at least 300, got 200"),
        ("table_cells.sh", ["540", "OUT", "walker2d:ppo"], "cell 'walker2d:ppo' is not ENV:ALGO:VARIANTS"),
        ("table_cells.sh", ["540", "OUT", "walker2d:ppo:rl:x"], "cell 'walker2d:ppo:rl:x' is not ENV:ALGO:VARIANTS"),
        ("table_cells.sh", ["540", "OUT", "walker:ppo:rl"], "cell 'walker:ppo:rl': unknown env 'walker'"),
        ("table_cells.sh", ["540", "OUT", "hopper:a2c:rl"], "cell 'hopper:a2c:rl': unknown algo 'a2c' (ppo or trpo)"),
        ("table_cells.sh", ["540", "OUT", "hopper:trpo:rl", "hopper:trpo:il,bc"], "cell 'hopper:trpo:il,bc': unknown variant 'bc'"),
        ("table_cells.sh", ["540", "OUT", "bogus/hopper:trpo:rl"], "cell 'bogus/hopper:trpo:rl': unknown study 'bogus'"),
        ("table_cells.sh", ["540", "OUT", "weighting/hopper:trpo:lfnd"], "cell 'weighting/hopper:trpo:lfnd': unknown variant 'lfnd'"),
        ("table_cells.sh", ["540", "OUT", "weighting/hopper:trpo"], "cell 'weighting/hopper:trpo' is not weighting/ENV:ALGO:VARIANTS"),
        ("table_cells.sh", ["540", "OUT", "noise_ratio/hopper:trpo:lfnd"], "is not noise_ratio/ENV:ALGO:VARIANTS:RATIOS"),
        ("table_cells.sh", ["540", "OUT", "noise_ratio/hopper:trpo:lfnd:0.5,2"], "noise ratio '2' is not a number in [0, 1]"),
        ("table_cells.sh", ["540", "OUT", "noise_identification/hopper:trpo:lfnd"], "is not noise_identification/ENV:ALGO"),
    ],
)
def test_gpu_scripts_refuse_bad_arguments_before_starting(tmp_path, script, args, message):
    """A misspelt option or cell must not silently run GPU runs other than those meant, nor some
    of the cells (device time is scarce): exit status 2, a message naming the argument, and
    nothing written."""
    args = [str(tmp_path / "out") if a == "OUT" else a for a in args]
    out = subprocess.run(["bash", str(ROOT / "experiments" / script), *args], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and message in out.stderr, (out.stdout, out.stderr)
    assert not (tmp_path / "out").exists()


def test_table_cells_keeps_more_time_for_evaluation_the_more_processes_share_the_card(tmp_path):
    """Each cell's sweep gets deadline_s = SECONDS - 25 and eval_reserve_s = 30 s per cell (60
    for humanoidstandup's, whose evaluations are slow), at least 70, and its share of the memory
    (here with a stand-in `python3` that records its arguments: nothing trains); with
    LFND_EVALUATE_STOPPED=0, 45 s (only the states' writing) and evaluate_stopped=0."""
    bin_dir, calls = tmp_path / "bin", tmp_path / "calls"
    bin_dir.mkdir()
    calls.mkdir()
    fake = bin_dir / "python3"
    fake.write_text(
        f'#!/bin/bash\n[ "$1" = "-c" ] && exec {sys.executable} "$@"\n'
        f'echo "XLA_PYTHON_CLIENT_MEM_FRACTION=$XLA_PYTHON_CLIENT_MEM_FRACTION $*" > {calls}/$$\n'
    )
    fake.chmod(0o755)
    env = dict(os.environ, PATH=f"{bin_dir}:{os.environ['PATH']}")
    script = str(ROOT / "experiments" / "table_cells.sh")
    hs = ["hopper:trpo:rl", "humanoidstandup:ppo:rl", "humanoidstandup:trpo:rl"]
    cases = (
        (["hopper:trpo:rl"], {"hopper": "70"}, 0.9, "1"),
        (["hopper:trpo:rl"] * 4, {"hopper": "120"}, 0.225, "1"),
        (hs, {"hopper": "90", "humanoidstandup": "180"}, 0.3, "1"),
        (hs, {"hopper": "45 evaluate_stopped=0", "humanoidstandup": "45 evaluate_stopped=0"}, 0.3, "0"),
    )
    for cells, reserves, share, evaluate_stopped in cases:
        for f in calls.iterdir():
            f.unlink()
        out = subprocess.run(
            ["bash", script, "540", str(tmp_path / "out"), *cells], capture_output=True, text=True, timeout=60,
            env=dict(env, LFND_EVALUATE_STOPPED=evaluate_stopped),
        )
        assert out.returncode == 0, out.stderr
        lines = [f.read_text() for f in calls.iterdir()]
        assert len(lines) == len(cells)
        for line in lines:
            assert line.startswith(f"XLA_PYTHON_CLIENT_MEM_FRACTION={share} -m experiments.sweep"), line
            env_name = line.split(" env=")[1].split()[0]
            assert f" deadline_s=515 eval_reserve_s={reserves[env_name]} -- " in line, line


def test_table_cells_runs_the_studies_at_the_tables_sizes(tmp_path):
    """A STUDY/ cell runs that study's CLI, at the table cells' sizes and with their deadline
    (noise identification has none), into OUT/<study>, logging to OUT/<study>_<cell>.log (a
    stand-in `python3` records the arguments: nothing trains)."""
    bin_dir, calls, out_dir = tmp_path / "bin", tmp_path / "calls", tmp_path / "out"
    bin_dir.mkdir()
    calls.mkdir()
    fake = bin_dir / "python3"
    fake.write_text(f'#!/bin/bash\n[ "$1" = "-c" ] && exec {sys.executable} "$@"\necho "$*" > {calls}/$$\n')
    fake.chmod(0o755)
    cells = ["weighting/hopper:trpo:rl,log", "noise_ratio/walker2d:ppo:lfnd,il:0,0.5", "noise_identification/hopper:ppo"]
    out = subprocess.run(
        ["bash", str(ROOT / "experiments" / "table_cells.sh"), "540", str(out_dir), *cells, "--", "seed=1"],
        capture_output=True, text=True, timeout=60, env=dict(os.environ, PATH=f"{bin_dir}:{os.environ['PATH']}"),
    )
    assert out.returncode == 0, out.stderr
    sizes = "size=gpu size.num_minibatches=8 num_timesteps=2e6 size.num_evals=20 size.num_eval_envs=64"
    trpo, ppo = "size.num_envs=512 size.batch_size=64", "size.num_envs=1024 size.batch_size=128"
    deadline = "deadline_s=515 eval_reserve_s=90"
    assert sorted(f.read_text().strip() for f in calls.iterdir()) == sorted([
        f"-m experiments.sweep study=weighting variants=rl,log env=hopper algo=trpo seeds=3 out={out_dir}/weighting {deadline} -- {sizes} {trpo} seed=1",
        f"-m experiments.noise_ratio variants=lfnd,il ratios=0,0.5 env=walker2d algo=ppo seeds=3 out={out_dir}/noise_ratio {deadline} -- {sizes} {ppo} seed=1",
        f"-m experiments.noise_identification env=hopper algo=ppo seeds=3 out={out_dir}/noise_identification -- {sizes} {ppo} seed=1",
    ])
    assert sorted(p.name for p in out_dir.glob("*.log")) == [
        "noise_identification_hopper_ppo.log", "noise_ratio_walker2d_ppo_lfnd_il_0_0.5.log", "weighting_hopper_trpo_rl_log.log",
    ]


def test_table_cells_knows_the_studies_variants():
    """`table_cells.sh` checks variants before any Python starts, from lists of its own: they must
    be `STUDIES["table"]`'s and `STUDIES["weighting"]`'s, or a cell would be refused (or passed)
    wrongly."""
    from experiments.options import STUDIES

    text = (ROOT / "experiments" / "table_cells.sh").read_text()
    for name, study in (("methods", "table"), ("weightings", "weighting")):
        line = next(x for x in text.splitlines() if x.startswith(f"{name}="))
        assert line.split('"')[1].split() == list(STUDIES[study])
