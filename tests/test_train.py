"""Training end to end on CPU: vmapped seeds, determinism, one program per iteration, learning."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import compiles_of_two_iterations
from overrides import PENDULUM

from lfnd_jax import Demonstrations, compose_config, make_train_fn, make_trainer
from lfnd_jax.demos import collect


def random_policy_return(env, key=jax.random.PRNGKey(3), n=8):
    uniform = lambda obs, k: jax.random.uniform(k, (1,), minval=-1, maxval=1)
    return collect(env, uniform, key, n, 1000).returns().mean()


@pytest.fixture(scope="module")
def lfnd_run(pendulum_env, noisy_demos):
    """LfND on the 50%-noisy set, 4 seeds in one program: keys 0, 1, 2 and 0 again."""
    cfg = compose_config(PENDULUM + ["method=lfnd", "num_timesteps=4e4", "size.num_evals=8"])
    train_fn = jax.jit(jax.vmap(make_train_fn(cfg, pendulum_env, noisy_demos)))
    keys = jax.random.split(jax.random.key(0), 3)
    keys = jnp.concatenate([keys, keys[:1]])
    _, metrics = train_fn(keys)
    return train_fn, keys, jax.device_get(metrics)


def test_vmapped_seeds_differ_and_same_key_repeats(lfnd_run):
    train_fn, keys, metrics = lfnd_run
    curves = metrics["eval"]["eval_return"]
    assert curves.shape == (4, 8)
    losses = metrics["iteration"]["loss_total"]
    for i in range(3):
        for j in range(i + 1, 3):
            assert not np.array_equal(losses[i], losses[j]), (i, j)
    np.testing.assert_array_equal(losses[0], losses[3])
    np.testing.assert_array_equal(curves[0], curves[3])
    _, again = train_fn(keys)
    np.testing.assert_array_equal(jax.device_get(again["iteration"]["loss_total"]), losses)


def test_lfnd_learns_from_noisy_demos(lfnd_run, pendulum_env, noisy_demos):
    _, _, metrics = lfnd_run
    random_return = random_policy_return(pendulum_env)
    best = metrics["eval"]["eval_return"][:3].max(axis=1)
    assert random_return < 30
    # Each seed balances the pole for hundreds of steps at some evaluation. Measured on the
    # cartpole: 1000 (the episode limit) for 3 of 3 seeds, by evaluation 2, 2 and 7 of 8; random: 4.
    assert (best > 10 * random_return).all(), (best, random_return)
    assert (best > 500).all() and best.mean() > 900, best
    it = metrics["iteration"]
    # The clean trajectories get the larger mean weights: AUROC 1 at every iteration.
    np.testing.assert_array_equal(it["demo_auroc"], 1.0)
    assert np.all((it["demo_weight_pos_frac"] > 0) & (it["demo_weight_pos_frac"] <= 1))


def test_demo_loss_has_no_effect_when_every_gain_is_negative(pendulum_env, clean_demos):
    """Demos with hugely negative rewards have Q << V, so one_zero gives w = 0 everywhere."""
    bad = Demonstrations.from_arrays(
        clean_demos.observations, clean_demos.actions, np.full_like(clean_demos.rewards, -1e3), lengths=clean_demos.lengths
    )
    overrides = PENDULUM + ["num_timesteps=2e3", "size.num_evals=1"]
    lfnd_cfg = compose_config(overrides + ["method=lfnd", "method.weighting=one_zero"])
    rl_cfg = compose_config(overrides + ["method=rl"])
    key = jax.random.key(7)
    lfnd_state, lfnd_m = jax.jit(make_train_fn(lfnd_cfg, pendulum_env, bad))(key)
    rl_state, rl_m = jax.jit(make_train_fn(rl_cfg, pendulum_env))(key)
    np.testing.assert_array_equal(lfnd_m["iteration"]["demo_weight_mean"], 0.0)
    np.testing.assert_array_equal(lfnd_m["iteration"]["demo_weight_pos_frac"], 0.0)
    np.testing.assert_array_equal(lfnd_m["iteration"]["loss_demo"], 0.0)
    for a, b in zip(jax.tree.leaves(lfnd_state.params), jax.tree.leaves(rl_state.params)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


def test_bootstrap_truncated_changes_only_the_weights_of_cut_trajectories(pendulum_env, noisy_demos):
    """`method.bootstrap_truncated`: one iteration from the same state weighs the trajectories
    that ended before the episode limit (the poor ones) exactly as without it, and those cut by
    the limit (the expert's, 1000 steps) otherwise."""

    def first_weights(on: bool):
        cfg = compose_config(PENDULUM + ["method=lfnd", f"method.bootstrap_truncated={str(on).lower()}"])
        trainer = make_trainer(cfg, pendulum_env, noisy_demos)
        state = jax.jit(trainer.init)(jax.random.key(0), trainer.demos)
        state, _ = jax.jit(trainer.iteration)(state, trainer.demos)
        return np.asarray(state.demo_weight_sum), jax.device_get(trainer.demos)

    off, inst = first_weights(False)
    on, _ = first_weights(True)
    np.testing.assert_array_equal(inst.truncated, noisy_demos.lengths == 1000)
    cut = inst.truncated[inst.traj_index] & inst.valid
    kept = ~inst.truncated[inst.traj_index] & inst.valid
    assert cut.any() and kept.any()
    np.testing.assert_allclose(on[kept], off[kept], rtol=1e-5, atol=1e-6)
    assert not np.allclose(on[cut], off[cut])


def test_unit_mean_weights_make_the_update_independent_of_delta(pendulum_env, noisy_demos):
    """`method.unit_mean_weights`: the linear form's δ only scales w, so with w / mean(w) one
    iteration from the same state gives the same parameters for δ = 10 and δ = 1000, while the
    reported weights (Eq. 6's) still differ 100-fold; without it, δ changes the update."""

    def one_iteration(delta: float, unit_mean: bool):
        cfg = compose_config(PENDULUM + ["method=lfnd", f"method.delta={delta}", f"method.unit_mean_weights={str(unit_mean).lower()}"])
        trainer = make_trainer(cfg, pendulum_env, noisy_demos)
        state = jax.jit(trainer.init)(jax.random.key(0), trainer.demos)
        state, metrics = jax.jit(trainer.iteration)(state, trainer.demos)
        return jax.device_get((state.params, metrics["demo_weight_mean"]))

    (p10, w10), (p1000, w1000) = one_iteration(10.0, True), one_iteration(1000.0, True)
    jax.tree.map(lambda a, b: np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6), p10, p1000)
    np.testing.assert_allclose(w10, 100 * w1000, rtol=1e-5)
    raw10, _ = one_iteration(10.0, False)
    raw1000, _ = one_iteration(1000.0, False)
    assert not all(jax.tree.leaves(jax.tree.map(lambda a, b: np.allclose(a, b, rtol=1e-4, atol=1e-6), raw10, raw1000)))


def test_normalize_with_demos_starts_the_statistics_from_the_demo_states(pendulum_env, noisy_demos):
    """`method.normalize_with_demos`: LfND's observation statistics start as the valid demo
    states' count, mean and variance (by hand with numpy), and the first rollout folds into
    them; off, they start empty, as brax's do."""
    valid = np.arange(noisy_demos.observations.shape[1])[None, :] < noisy_demos.lengths[:, None]
    states = np.asarray(noisy_demos.observations)[valid]

    def stats(on: bool):
        cfg = compose_config(PENDULUM + ["method=lfnd", f"method.normalize_with_demos={str(on).lower()}"])
        trainer = make_trainer(cfg, pendulum_env, noisy_demos)
        state = jax.jit(trainer.init)(jax.random.key(0), trainer.demos)
        return jax.device_get(state.normalizer), trainer, state

    off, _, _ = stats(False)
    assert float(off.count) == 0.0
    on, trainer, state = stats(True)
    assert float(on.count) == len(states)
    np.testing.assert_allclose(on.mean, states.mean(axis=0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(on.m2 / on.count, states.var(axis=0), rtol=1e-4, atol=1e-6)
    state, _ = jax.jit(trainer.iteration)(state, trainer.demos)
    rollout_samples = trainer.schedule.env_steps_per_iter
    assert float(state.normalizer.count) == len(states) + rollout_samples


def test_one_training_iteration_is_one_xla_program(pendulum_env, noisy_demos):
    """Rollout, GAE, demo weights and every SGD epoch compile into a single executable."""
    cfg = compose_config(PENDULUM + ["method=lfnd"])
    trainer = make_trainer(cfg, pendulum_env, noisy_demos)
    state = jax.jit(trainer.init)(jax.random.key(0), trainer.demos)
    first, total = compiles_of_two_iterations(trainer, state)
    assert first == 1, "the first iteration must compile exactly one program"
    assert total == 1, "the second iteration must not compile anything"



def test_evaluation_stops_when_every_episode_has_ended(pendulum_env):
    """`evaluate_params` ends its loop once all eval episodes are over; its figures equal those
    of stepping to the time limit with finished episodes masked out (written here as a scan)."""
    from lfnd_jax.envs import eval_env

    trainer = make_trainer(compose_config(PENDULUM + ["method=rl"]), pendulum_env)
    params, stats = trainer.networks.init(jax.random.PRNGKey(5)), trainer.init(jax.random.key(0)).normalizer
    key, n = jax.random.PRNGKey(7), trainer.schedule.num_eval_envs
    env = eval_env(pendulum_env, trainer.schedule.episode_length)

    def to_the_limit():
        def step(carry, _):
            state, ret, length, active = carry
            state = jax.vmap(env.step)(state, jnp.tanh(trainer.networks.dist(params, stats, state.obs)[0]))
            return (state, ret + active * state.reward, length + active, active & (state.done == 0)), None

        start = (jax.vmap(env.reset)(jax.random.split(key, n)), jnp.zeros(n), jnp.zeros(n), jnp.ones(n, bool))
        (_, ret, length, _), _ = jax.lax.scan(step, start, None, length=trainer.schedule.episode_length)
        return ret, length

    ret, length = jax.jit(to_the_limit)()
    got = jax.jit(trainer.evaluate_params)(params, stats, key)
    assert float(length.max()) < trainer.schedule.episode_length  # an untrained policy drops the pole early
    np.testing.assert_allclose(got["eval_return"], ret.mean(), rtol=1e-6)
    np.testing.assert_allclose(got["eval_return_std"], ret.std(), rtol=1e-6)
    np.testing.assert_allclose(got["eval_length"], length.mean(), rtol=1e-6)


def test_train_evaluates_its_snapshots_as_a_loop_of_chunks_does(pendulum_env, noisy_demos):
    """`train` keeps the policy after each chunk and evaluates them all at the end, vmapped in one
    rollout; its figures and final state are those of `init` then `chunk` after `chunk`."""
    cfg = compose_config(PENDULUM + ["method=lfnd", "num_timesteps=4e3", "size.num_evals=3"])
    trainer = make_trainer(cfg, pendulum_env, noisy_demos)
    demos, key = trainer.demos, jax.random.key(2)
    final, metrics = jax.jit(trainer.train)(key, demos)
    state = jax.jit(trainer.init)(key, demos)
    chunk = jax.jit(trainer.chunk)
    looped = []
    for _ in range(trainer.schedule.num_evals):
        state, (_, m_eval) = chunk(state, demos)
        looped.append(jax.device_get(m_eval))
    for name in ("eval_return", "eval_return_std", "eval_length"):
        np.testing.assert_allclose(metrics["eval"][name], [m[name] for m in looped], rtol=1e-5, atol=1e-4)
    assert np.ptp(metrics["eval"]["eval_return"]) > 0  # three different policies were evaluated
    for a, b in zip(jax.tree.leaves(final.replace(key=None)), jax.tree.leaves(state.replace(key=None))):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(jax.random.key_data(final.key), jax.random.key_data(state.key))


def test_snapshots_evaluated_in_turn_or_in_one_rollout_agree(pendulum_env):
    """`evaluate_in_turn` (the CPU's order in `evaluate_snapshots`) and `evaluate_in_one_rollout`
    (the accelerators') give the same figures for snapshots whose episodes end at different times."""
    trainer = make_trainer(compose_config(PENDULUM + ["method=rl"]), pendulum_env)
    stats = jax.tree.map(lambda x: jnp.stack([x] * 3), trainer.init(jax.random.key(0)).normalizer)
    params = jax.vmap(trainer.networks.init)(jax.random.split(jax.random.PRNGKey(5), 3))
    keys = jax.random.split(jax.random.PRNGKey(7), 3)
    in_turn = jax.jit(trainer.evaluate_in_turn)(params, stats, keys)
    at_once = jax.jit(trainer.evaluate_in_one_rollout)(params, stats, keys)
    assert np.ptp(at_once["eval_length"]) > 0  # the snapshots' episodes last different times
    for name in ("eval_return", "eval_return_std", "eval_length"):
        np.testing.assert_allclose(in_turn[name], at_once[name], rtol=1e-5, atol=1e-5)
