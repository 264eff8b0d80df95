"""The paper's baselines (issue 5): IL, LbA and POfD next to RL, LfND and LfND-noW.

Unit tests check the new loss terms against hand-computed values and LbA's pre-training; then
every (method x algo) pair trains 2 seeds as `jax.jit(jax.vmap(train_fn))` for 2 iterations on
the cartpole (LfND's one_zero and log forms as run-time weightings, both in one program).
Those programs are compiled with XLA's backend optimisation off (FAST_COMPILE): it halves the CPU
compile time (measured ~32 s -> ~17 s per brax inverted_pendulum program on 2 cores) and changes
no semantics, only how fast the code runs, which these tests do not measure.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from omegaconf import OmegaConf
import optax
import pytest
from conftest import compiles_of_two_iterations
from overrides import PENDULUM

from experiments.options import resolved
from experiments.programs import compile_all, program, run_program
from lfnd_jax import compose_config, losses, make_train_fn, make_trainer, pofd
from lfnd_jax import config as C
from lfnd_jax import normalize as norm
from lfnd_jax.algos import bc
from lfnd_jax.demos import collect, instances
from lfnd_jax.weighting import weight_spec

FAST_COMPILE = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}
# 600 steps at 320 steps per iteration (size=tiny, unroll 5): 2 iterations, one evaluation.
SMOKE = PENDULUM + ["num_timesteps=600", "size.num_evals=1"]
METHODS = {
    "rl": ["method=rl"],
    "lfnd": ["method=lfnd", "method.weighting=linear"],
    "lfnd_now": ["method=lfnd_now"],
    "il": ["method=il"],
    "lba": ["method=lba", "method.pretrain_steps=50"],
    "pofd": ["method=pofd"],
}


def train_seeds(cfg, env, demos, keys):
    """Run `jax.jit(jax.vmap(train_fn))` on `keys`, compiled with FAST_COMPILE: (states, metrics)."""
    train = jax.jit(jax.vmap(make_train_fn(cfg, env, demos))).lower(keys).compile(compiler_options=FAST_COMPILE)
    return train(keys)


# ----------------------------------------------------------------------------------------------
# Loss terms, by hand
# ----------------------------------------------------------------------------------------------


def test_discriminator_loss_hand_computed():
    # D = sigmoid(logit): agent pairs at D = 0.5 and 0.75, demo pairs at D = 0.5 and 0.25.
    agent, demo = jnp.array([0.0, np.log(3.0)]), jnp.array([0.0, -np.log(3.0)])
    expected = -(np.log(0.5) + np.log(0.75)) / 2 - (np.log(1 - 0.5) + np.log(1 - 0.25)) / 2  # = ln(8/3)
    np.testing.assert_allclose(losses.discriminator_loss(agent, demo), expected, rtol=1e-6)
    np.testing.assert_allclose(expected, np.log(8 / 3), rtol=1e-12)
    # Confident and right costs ~0; confident and wrong costs ~|logit|, finite (no log(0)).
    np.testing.assert_allclose(losses.discriminator_loss(jnp.array([50.0]), jnp.array([-50.0])), 0.0, atol=1e-6)
    np.testing.assert_allclose(losses.discriminator_loss(jnp.array([-50.0]), jnp.array([50.0])), 100.0, rtol=1e-6)


def test_pofd_reward_hand_computed():
    reward = jnp.array([1.0, 1.0, 1.0, 2.0])
    logits = jnp.array([0.0, np.log(3.0), -100.0, 100.0])  # D = 0.5, 0.75, ~0 (clipped), ~1 (clipped)
    shaped = losses.pofd_reward(reward, logits, 0.1)
    expected = [1 + 0.1 * np.log(2.0), 1 + 0.1 * np.log(4 / 3), 1 + 0.1 * np.log(1e6), 2 + 0.1 * 1e-6]
    np.testing.assert_allclose(shaped, expected, rtol=1e-6)
    np.testing.assert_array_equal(losses.pofd_reward(reward, logits, 0.0), reward)


def test_imitation_loss_is_bc_loss_with_uniform_weights():
    np.testing.assert_allclose(losses.imitation_loss(jnp.array([-1.0, -2.0, -3.0])), 2.0)
    log_prob = jax.random.normal(jax.random.PRNGKey(0), (37,)) - 2.0
    np.testing.assert_allclose(losses.imitation_loss(log_prob), losses.bc_loss(log_prob, jnp.ones(37)), rtol=1e-6)


def test_discriminator_steps_separate_agent_from_demo_pairs():
    """Agent pairs around +1, demo pairs around -1: a few Adam steps make D tell them apart."""
    disc = pofd.make_discriminator(3, 2, (16,))
    k1, k2, k3, k4 = jax.random.split(jax.random.PRNGKey(0), 4)
    agent = (jax.random.normal(k1, (256, 3)) + 1.0, jnp.full((256, 2), 0.5))
    demos = (jax.random.normal(k2, (64, 3)) - 1.0, jnp.full((64, 2), -0.5))
    stats = norm.update(norm.init(3), jnp.concatenate([agent[0], demos[0]]))
    params = disc.init(k3)
    optimizer = optax.adam(1e-2)
    before = losses.discriminator_loss(disc.logits(params, stats, *agent), disc.logits(params, stats, *demos))
    demo_pairs = (*demos, jnp.ones(64, bool))
    new, _, mean_loss = jax.jit(lambda p, k: pofd.update(disc, p, optimizer.init(p), optimizer, stats, agent, demo_pairs, k, 20))(
        params, k4
    )
    after = losses.discriminator_loss(disc.logits(new, stats, *agent), disc.logits(new, stats, *demos))
    assert after < 0.5 * before and np.isfinite(mean_loss)
    assert jax.nn.sigmoid(disc.logits(new, stats, *agent)).mean() > 0.8
    assert jax.nn.sigmoid(disc.logits(new, stats, *demos)).mean() < 0.2


# ----------------------------------------------------------------------------------------------
# Config
# ----------------------------------------------------------------------------------------------


def test_baseline_configs_compose():
    m = C.to_train_config(compose_config(["method=lba"])).method
    assert (m.name, m.pretrain_steps, m.freeze_statistics) == ("lba", 10000, True)
    m = C.to_train_config(compose_config(["method=pofd"])).method
    assert (m.name, m.pofd_lambda, m.d_steps, m.d_learning_rate, list(m.d_hidden_sizes)) == ("pofd", 0.1, 5, 3e-4, [100, 100])
    assert C.to_train_config(compose_config(["method=il"])).method.name == "il"
    assert {"il", "lba", "pofd"} <= set(C.DEMO_METHODS) and "rl" not in C.DEMO_METHODS


@pytest.mark.parametrize(
    "method, field, value, pattern",
    [
        ("pofd", "name", "gail", r"unknown method 'gail'; valid: rl, lfnd, lfnd_now, il, lba, pofd"),
        ("lba", "pretrain_steps", -1, r"method\.pretrain_steps must be >= 0"),
        ("pofd", "pofd_lambda", -0.1, r"method\.pofd_lambda must be >= 0"),
        ("pofd", "d_steps", 0, r"method\.d_steps must be >= 1"),
        ("pofd", "d_learning_rate", 0.0, r"method\.d_learning_rate must be > 0"),
        ("pofd", "d_hidden_sizes", [], r"method\.d_hidden_sizes must be a non-empty list"),
        ("pofd", "pretrain_steps", 5, r"method\.pretrain_steps does not apply to method=pofd, .*; method\.pretrain_steps is for method=lba$"),
        ("il", "d_steps", 2, r"method\.d_steps does not apply to method=il, which reads method\.demo_batch_size, method\.demo_fits_scale; "),
        ("lfnd", "freeze_statistics", False, r"method\.freeze_statistics does not apply to method=lfnd, .*; method\.freeze_statistics is for method=lba$"),
    ],
)
def test_baseline_config_rejects(method, field, value, pattern):
    cfg = C.to_train_config(compose_config([f"method={method}"]))
    with pytest.raises(C.ConfigError, match=pattern):
        C.validate(dataclasses.replace(cfg, method=dataclasses.replace(cfg.method, **{field: value})))


def test_method_keys_match_the_method_yamls():
    """Each conf/method/*.yaml sets exactly the keys its method reads (LfND-noW's also pins
    `weighting: uniform`, which it does not read), and every method key is read by some method."""
    for name in C.METHOD_NAMES:
        keys = set(OmegaConf.load(C.CONF_DIR / "method" / f"{name}.yaml")) - {"name"}
        assert keys - {"weighting"} == set(C.METHOD_KEYS[name]) - {"weighting"}, name
        assert ("weighting" in keys) == (name in C.JOINT_METHODS), name
    read = {key for keys in C.METHOD_KEYS.values() for key in keys}
    assert read == {f.name for f in dataclasses.fields(C.MethodConfig)} - {"name"}


def test_method_keys_at_their_defaults_pass_for_every_method():
    for name in C.METHOD_NAMES:
        C.check_method_keys(C.MethodConfig(name=name))
        C.check_method_keys(C.method_defaults(name))


@pytest.mark.parametrize("method", ["il", "lba", "pofd"])
def test_baselines_need_demos(pendulum_env, method):
    cfg = compose_config(PENDULUM + [f"method={method}"])
    with pytest.raises(C.ConfigError, match=f"method={method} needs demonstrations"):
        make_train_fn(cfg, pendulum_env, None)
    trainer = make_trainer(cfg, pendulum_env)  # a trainer for sets passed at run time
    with pytest.raises(C.ConfigError, match=f"method={method} needs demonstrations"):
        jax.eval_shape(trainer.init, jax.random.key(0), None)


@pytest.mark.parametrize("method", ["rl", "il"])
def test_a_weighting_is_refused_where_nothing_is_weighted(pendulum_env, clean_demos, method):
    trainer = make_trainer(compose_config(PENDULUM + [f"method={method}"]), pendulum_env)
    demos = None if method == "rl" else trainer.instances(clean_demos)
    with pytest.raises(C.ConfigError, match=f"method={method} weighs no demo instances; a weighting applies to: lfnd, lfnd_now"):
        jax.eval_shape(trainer.init, jax.random.key(0), demos, weight_spec("log", 10.0))


def test_pofd_rejects_more_discriminator_steps_than_pairs(pendulum_env, clean_demos):
    with pytest.raises(C.ConfigError, match=r"method\.d_steps \(100000\) must be <= the pairs of one rollout \(320\)"):
        make_trainer(compose_config(PENDULUM + ["method=pofd", "method.d_steps=100000"]), pendulum_env, clean_demos)


# ----------------------------------------------------------------------------------------------
# LbA's pre-training
# ----------------------------------------------------------------------------------------------


def test_lba_pretraining_lowers_demo_nll(pendulum_env, clean_demos):
    """Same key: rl's init is LbA's before pre-training (same networks, same critic)."""
    key = jax.random.key(0)
    lba_cfg = lambda steps: compose_config(PENDULUM + ["method=lba", f"method.pretrain_steps={steps}"])
    lba = make_trainer(lba_cfg(200), pendulum_env, clean_demos)
    rl = make_trainer(compose_config(PENDULUM + ["method=rl"]), pendulum_env)
    lba_state, rl_state = jax.jit(lba.init)(key, lba.demos), jax.jit(rl.init)(key)
    inst = instances(clean_demos, 0.97)
    valid = np.asarray(inst.valid)
    # LbA's normaliser starts as the (valid) demo states' statistics.
    np.testing.assert_allclose(lba_state.normalizer.mean, np.asarray(inst.observations)[valid].mean(0), rtol=1e-4, atol=1e-5)
    assert lba_state.normalizer.count == clean_demos.lengths.sum() == inst.num_valid
    nll = lambda params: float(bc.demo_nll(params, lba.networks, lba_state.normalizer, inst.observations, inst.actions, inst.valid))
    before, after = nll(rl_state.params), nll(lba_state.params)
    assert after < before - 0.25, (before, after)
    for a, b in zip(jax.tree.leaves(lba_state.params.value), jax.tree.leaves(rl_state.params.value)):
        np.testing.assert_array_equal(a, b)
    # Zero pre-training steps: exactly rl's initial policy.
    untrained = jax.jit(make_trainer(lba_cfg(0), pendulum_env).init)(key, inst)
    for a, b in zip(jax.tree.leaves(untrained.params), jax.tree.leaves(rl_state.params)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("freeze", [True, False])
def test_lba_statistics_stay_those_of_pre_training_unless_told(pendulum_env, clean_demos, freeze):
    """`method.freeze_statistics` (LbA): on, an iteration leaves the demo states' statistics
    exactly as pre-training used them; off, its rollout folds into them."""
    cfg = compose_config(PENDULUM + ["method=lba", "method.pretrain_steps=5", f"method.freeze_statistics={str(freeze).lower()}"])
    trainer = make_trainer(cfg, pendulum_env, clean_demos)
    state = jax.jit(trainer.init)(jax.random.key(0), trainer.demos)
    after, _ = jax.jit(trainer.iteration)(state, trainer.demos)
    before, after = jax.device_get((state.normalizer, after.normalizer))
    assert float(before.count) == float(clean_demos.lengths.sum())
    if freeze:
        for a, b in zip(jax.tree.leaves(after), jax.tree.leaves(before)):
            np.testing.assert_array_equal(a, b)
    else:
        assert float(after.count) == float(before.count) + trainer.schedule.env_steps_per_iter
        assert not np.allclose(after.mean, before.mean)


@pytest.mark.parametrize("fits_scale", [True, False])
def test_il_moves_the_policy_scale_only_if_its_nll_fits_scale(pendulum_env, clean_demos, fits_scale):
    """`method.demo_fits_scale` (IL, LbA's pre-training): IL's only loss is the demo NLL, so with
    it off an iteration leaves the learned scale vector exactly as it was and moves the rest."""
    cfg = compose_config(PENDULUM + ["method=il", f"method.demo_fits_scale={str(fits_scale).lower()}"])
    trainer = make_trainer(cfg, pendulum_env, clean_demos)
    state = jax.jit(trainer.init)(jax.random.key(0), trainer.demos)
    after, _ = jax.jit(trainer.iteration)(state, trainer.demos)
    before, after = jax.device_get((state.params.policy["params"], after.params.policy["params"]))
    assert fits_scale == (not np.array_equal(after["constant_outputs"], before["constant_outputs"]))
    assert not np.array_equal(after["Dense_0"]["kernel"], before["Dense_0"]["kernel"])


# ----------------------------------------------------------------------------------------------
# Every (method x algo): jit(vmap(train_fn)) over 2 seeds, 2 iterations
# ----------------------------------------------------------------------------------------------


def check_runs(state, metrics, method: str, runs: tuple) -> None:
    """Shapes, finiteness and the method's own metrics of `runs`-shaped 2-iteration runs whose last
    axis is 2 seeds (their losses differ)."""
    it, ev = jax.device_get(metrics["iteration"]), jax.device_get(metrics["eval"])
    assert ev["eval_return"].shape == (*runs, 1) and np.isfinite(ev["eval_return"]).all() and (ev["eval_return"] > 0).all()
    for name, values in it.items():
        assert values.shape == (*runs, 2), name
        if name != "train_episode_return":  # NaN where no training episode ended
            assert np.isfinite(values).all(), name
    assert not np.array_equal(it["loss_total"][..., 0, :], it["loss_total"][..., 1, :])
    np.testing.assert_array_equal(state.iteration, 2)
    if method == "il":
        np.testing.assert_array_equal(it["train_episodes"], 0)  # no rollout
        assert set(it) == {"loss_total", "loss_demo", "train_episode_return", "train_episodes", "nonfinite"}
    else:
        assert (it["train_episodes"] > 0).any()
    assert ("demo_weight_mean" in it) == method.startswith("lfnd")
    if method == "lfnd_now":
        np.testing.assert_array_equal(it["demo_weight_mean"], 1.0)
    if method == "pofd":
        for name in ("disc_agent_prob", "disc_demo_prob"):
            assert ((it[name] > 0) & (it[name] < 1)).all(), name
        # -lambda_1 log D >= 0 and ~ lambda_1 log 2 while D is still ~ 1/2.
        assert ((it["pofd_bonus_mean"] > 0) & (it["pofd_bonus_mean"] < 0.1 * np.log(1e6))).all()
        assert jax.tree.leaves(state.disc_params) and jax.tree.leaves(state.disc_opt_state)
    else:
        assert state.disc_params == () and state.disc_opt_state == ()


@pytest.mark.parametrize("algo", ["ppo", "trpo"])
@pytest.mark.parametrize("method", list(METHODS))
def test_every_method_and_algo_trains_vmapped_seeds(pendulum_env, noisy_demos, method, algo):
    cfg = compose_config(SMOKE + METHODS[method] + [f"algo={algo}"])
    keys = jax.random.split(jax.random.key(0), 2)
    state, metrics = train_seeds(cfg, pendulum_env, None if method == "rl" else noisy_demos, keys)
    check_runs(state, metrics, method, (2,))


@pytest.mark.parametrize("algo", ["ppo", "trpo"])
def test_lfnd_weight_forms_train_vmapped_in_one_program(pendulum_env, noisy_demos, algo):
    """LfND's other forms (one_zero, log; linear is above) as run-time `WeightSpec`s, 2 forms x 2
    seeds in one program built by `experiments.programs.program`, as the sweeps train them (one
    compile for both forms instead of one each)."""
    train_cfg, _ = resolved(SMOKE + ["method=lfnd", f"algo={algo}"])
    specs = [weight_spec("one_zero", 10.0), weight_spec("log", 10.0)]
    prog = program(train_cfg, pendulum_env, [noisy_demos, noisy_demos], 2, specs)
    run = run_program(compile_all([prog], 1, FAST_COMPILE)[0], prog)
    state, metrics = run.states, run.metrics
    check_runs(state, metrics, "lfnd", (2, 2))
    mean, pos = (jax.device_get(metrics["iteration"][k]) for k in ("demo_weight_mean", "demo_weight_pos_frac"))
    # one_zero's weights are 1{g >= 0} (Eq. 5), so their mean is the fraction of positive weights;
    # log's, log(max(g, 1)) (Eq. 7), are not.
    np.testing.assert_allclose(mean[0], pos[0], rtol=1e-6)
    assert not np.allclose(mean[1], pos[1])


def test_one_pofd_iteration_is_one_xla_program(pendulum_env, noisy_demos):
    """Rollout, discriminator steps, reshaped reward and the PPO epochs: one executable, compiled once."""
    trainer = make_trainer(compose_config(PENDULUM + ["method=pofd"]), pendulum_env, noisy_demos)
    state = jax.jit(trainer.init)(jax.random.key(0), trainer.demos)
    assert compiles_of_two_iterations(trainer, state) == (1, 1)


# ----------------------------------------------------------------------------------------------
# IL learns from clean demos
# ----------------------------------------------------------------------------------------------


def test_il_learns_from_clean_demos(pendulum_env, clean_demos):
    """20 iterations x 16 Adam steps of BC on the clean cartpole demos balance the pole for long."""
    uniform = lambda obs, k: jax.random.uniform(k, (1,), minval=-1, maxval=1)
    random_return = float(collect(pendulum_env, uniform, jax.random.PRNGKey(3), 8, 1000).returns().mean())
    cfg = compose_config(PENDULUM + ["method=il", "num_timesteps=6400", "size.num_evals=2"])
    keys = jax.random.split(jax.random.key(0), 2)
    _, metrics = train_seeds(cfg, pendulum_env, clean_demos, keys)
    returns = jax.device_get(metrics["eval"]["eval_return"])
    nll = jax.device_get(metrics["iteration"]["loss_demo"])
    assert random_return < 30
    assert (returns[:, -1] > 10 * random_return).all(), (returns, random_return)
    assert returns[:, -1].mean() > 400, returns  # measured on the cartpole: 1000 (the episode limit) and 527 (random: 4)
    assert (nll[:, -1] < nll[:, 0]).all()
