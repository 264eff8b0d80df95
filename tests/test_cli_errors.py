"""Bad input to `python -m lfnd_jax.train`: one line on stderr, exit code 2, nothing compiled.

All cases run as subprocesses at once (a module fixture), since each costs an interpreter start.
"""

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from fresh_main import run_main
from overrides import PENDULUM

ROOT = Path(__file__).resolve().parents[1]
P = PENDULUM
ENVS = "cartpole, halfcheetah, hopper, humanoid, humanoidstandup, inverted_pendulum, walker2d"

# (arguments, message on stderr); "{tmp}" is the fixture's directory of bad files.
CASES = [
    (P[1:] + ["env=bogus"], f"unknown env 'bogus'; valid: {ENVS}"),
    (P + ["algo=sac"], "unknown algo 'sac'; valid: ppo, trpo"),
    (P + ["method=gail"], "unknown method 'gail'; valid: "),
    (P[:1] + ["size=huge"], "unknown size 'huge'; valid: auto, cpu, gpu, tiny"),
    (P + ["method=lfnd", "method.weighting=bogus"], "unknown method.weighting 'bogus'; valid: one_zero, linear, log, uniform"),
    (P + ["env.backend=physx"], "unknown env.backend 'physx'; valid: mjx, generalized, positional, spring, jax"),
    (P + ["env.backend=mjx"], "env.backend 'mjx' is a brax backend; env 'cartpole' is pure JAX: use env.backend=jax"),
    (["env=walker2d", "env.backend=jax"], "env.backend 'jax' is only for cartpole; env 'walker2d' runs on mjx, generalized, positional, spring"),
    (P + ["method=lfnd", "method.delta=-1"], "method.delta must be > 0, got -1.0"),
    (P + ["method=lfnd", "method.lam=-0.5"], "method.lam must be >= 0, got -0.5"),
    (P + ["method=il", "method.delta=5"], "method.delta does not apply to method=il, which reads method.demo_batch_size, method.demo_fits_scale; method.delta is for method=lfnd"),
    (P + ["method=lfnd_now", "method.unit_mean_weights=true"], "method.unit_mean_weights does not apply to method=lfnd_now, which reads method.lam, method.bootstrap_truncated, method.normalize_with_demos, method.demo_batch_size, method.demo_fits_scale; method.unit_mean_weights is for method=lfnd"),
    (P + ["method=rl", "method.normalize_with_demos=true"], "method.normalize_with_demos does not apply to method=rl, which reads no method.* keys; method.normalize_with_demos is for method=lfnd/lfnd_now"),
    (P + ["method=lfnd", "method.weighting=log", "method.delta=20"], "method.delta is the linear weighting's (Eq. 6) and method.weighting is 'log'"),
    (P + ["method=rl", "size.num_envs=5"], "size.num_envs (5) must divide size.batch_size * size.num_minibatches (64)"),
    (P + ["num_timesteps=0"], "num_timesteps must be > 0, got 0.0"),
    (P + ["num_timesteps=-1e5"], "num_timesteps must be > 0, got -100000.0"),
    (P + ["size.episode_length=0"], "size.episode_length must be >= 1, got 0"),
    (P + ["env.episode_length=-5"], "env.episode_length must be >= 1, got -5"),
    (P + ["seed=-1"], "seed must be >= 0, got -1"),
    (P + ["seed=abc"], "seed: Value 'abc' of type 'str' could not be converted to Integer"),
    (P + ["foo=1"], "unknown config key 'foo'"),
    (P + ["method.bogus=2"], "unknown config key 'method.bogus'"),
    (P + ["seed"], "cannot parse the arguments: Error parsing override 'seed'"),
    (P + ["env.discounting=1.5"], "env.discounting must be in (0, 1], got 1.5"),
    (P + ["algo.clip_eps=0"], "algo.clip_eps must be > 0, got 0.0"),
    (P + ["algo=trpo", "algo.max_kl=0"], "algo.max_kl must be > 0, got 0.0"),
    (P + ["method=rl", "size.num_evals=0"], "size.num_evals must be >= 1, got 0"),
    (P + ["checkpoint_every=-1"], "checkpoint_every must be >= 0 (0: no checkpoints), got -1"),
    (P + ["keep_checkpoints=0"], "keep_checkpoints must be >= 1, got 0"),
    (P + ["method=lfnd", "demos=/nonexistent/demos.npz"], "demos '/nonexistent/demos.npz' is neither a file nor an env name"),
    (P + ["method=il"], "no shipped demonstration set for env 'cartpole' (looked for "),
    (
        P + ["method=lfnd", "demos={tmp}/no_rewards.npz"],
        "{tmp}/no_rewards.npz: missing field(s) rewards; expected observations, actions, rewards, lengths",
    ),
    (P + ["method=lfnd", "demos=walker2d"], "walker2d.npz: field 'observations': expected obs size 4 (the env's), found 17"),
    (
        P + ["method=lfnd", "demos={tmp}/obs3.npz"],
        "{tmp}/obs3.npz: field 'observations': expected obs size 4 (the env's), found 3",
    ),
    (P + ["method=rl", "run_dir={tmp}/used"], "{tmp}/used already holds checkpoints: continue that run with resume={tmp}/used"),
    (
        P + ["method=rl", "distributed=true", "checkpoint_every=0"],
        "distributed=true could not connect the processes: set JAX_COORDINATOR_ADDRESS (host:port of process 0), "
        "JAX_NUM_PROCESSES and JAX_PROCESS_ID, or launch on a cluster jax detects",
    ),
    (["resume=/nonexistent/run"], "run directory /nonexistent/run does not exist"),
    (["resume={tmp}/empty"], "{tmp}/empty is not a run directory: it has no config.yaml"),
    (["resume={tmp}/garbage"], "{tmp}/garbage/config.yaml is not a lfnd_jax run config (unknown config key 'bogus'"),
    (
        ["resume={tmp}/empty", "seed=3"],
        "resume=RUN_DIR takes the run's config from RUN_DIR/config.yaml and no other arguments; drop: seed=3",
    ),
]


# Caught by `config.check_overrides` before jax is imported: a typo costs an interpreter start.
BEFORE_JAX = [
    (["env=cartpole", "method=il", "method.delta=5"], "method.delta does not apply to method=il"),
    (["env=cartpole", "method=lfnd", "demos=/nonexistent/demos.npz"], "demos '/nonexistent/demos.npz' is neither a file nor an env name"),
    (["env=cartpole", "method=il"], "no shipped demonstration set for env 'cartpole' (looked for "),
    (["env=cartpole", "method=rl", "size=tiny", "size.num_envs=5"], "size.num_envs (5) must divide"),
]


@pytest.mark.parametrize("args, message", BEFORE_JAX, ids=[" ".join(args) for args, _ in BEFORE_JAX])
def test_config_errors_come_before_jax_is_imported(args, message):
    stdout, stderr = run_main("lfnd_jax.train", args, ROOT)
    assert stdout == ["2", "False"], stderr
    assert stderr.startswith(f"error: {message}") and stderr.count("\n") == 1, stderr


def bad_files(tmp: Path) -> None:
    """Demo files with a missing field / the wrong obs size; run dirs that cannot be resumed."""
    obs, actions, rewards = np.zeros((2, 5, 4), np.float32), np.zeros((2, 5, 1), np.float32), np.zeros((2, 5), np.float32)
    np.savez(tmp / "no_rewards.npz", observations=obs, actions=actions, lengths=np.array([5, 5]))
    np.savez(tmp / "obs3.npz", observations=obs[..., :3], actions=actions, rewards=rewards, lengths=np.array([5, 5]))
    (tmp / "empty").mkdir()
    (tmp / "garbage").mkdir()
    (tmp / "garbage" / "config.yaml").write_text("bogus: 1\n")
    (tmp / "used" / "checkpoints" / "4").mkdir(parents=True)


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad")
    bad_files(tmp)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for name in ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID"):  # distributed=true finds no process 0
        env.pop(name, None)

    def cli(args):
        args = [a.replace("{tmp}", str(tmp)) for a in args]
        return subprocess.run(
            [sys.executable, "-m", "lfnd_jax.train", *args], capture_output=True, text=True, cwd=tmp, env=env, timeout=300
        )

    with ThreadPoolExecutor(max_workers=3) as pool:
        results = list(pool.map(cli, [args for args, _ in CASES]))
    return tmp, results


@pytest.mark.parametrize("case", range(len(CASES)), ids=[" ".join(args[len(P) :] if args[:1] == P[:1] else args) for args, _ in CASES])
def test_bad_input_is_one_line_and_exit_code_2(outcomes, case):
    tmp, results = outcomes
    out, message = results[case], CASES[case][1].replace("{tmp}", str(tmp))
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2, (out.stdout[-2000:], out.stderr[-2000:])
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], out.stderr
    assert "compiled in" not in out.stdout
