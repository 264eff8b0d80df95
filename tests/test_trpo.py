"""TRPO (`algo=trpo`): CG, Fisher-vector products, the trust-region step and its line search
against numpy / explicit-Hessian references, then whole vmapped training runs on CPU.

KL tolerance: the line search compares the float32 mean KL against beta inside the program;
the numpy recomputation here (float64, from the same float32 network outputs) differs from it by
the cancellation error of the KL formula (terms of O(1) summing to O(1e-2): ~1e-7 absolute,
~1e-5 relative). A relative tolerance of 1e-3 leaves a 100x margin over that and is still far
below what any real violation looks like (an unscaled or un-backtracked step overshoots beta by
factors, the line search halves steps).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import ACT, OBS, compiles_of_two_iterations, trpo_hyper
from overrides import PENDULUM
from jax.flatten_util import ravel_pytree

from lfnd_jax import compose_config, make_train_fn, make_trainer
from lfnd_jax import config as C
from lfnd_jax import normalize as norm
from lfnd_jax.algos import trpo
from lfnd_jax.demos import collect
from lfnd_jax.networks import make_networks

KL_RTOL = 1e-3


# ----------------------------------------------------------------------------------------------
# Config
# ----------------------------------------------------------------------------------------------


def test_trpo_config_composes():
    a = C.to_train_config(compose_config(["algo=trpo"])).algo
    assert (a.name, a.max_kl, a.cg_iters, a.cg_damping, a.max_backtracks, a.backtrack_coef) == ("trpo", 0.01, 10, 0.1, 10, 0.5)
    assert (a.kl_on_demos, a.value_learning_rate, a.value_epochs) == (True, 1e-3, 10)


@pytest.mark.parametrize(
    "field, value, pattern",
    [
        ("name", "sac", r"unknown algo 'sac'; valid: ppo, trpo"),
        ("max_kl", 0.0, r"algo\.max_kl must be > 0"),
        ("cg_iters", 0, r"algo\.cg_iters must be >= 1"),
        ("cg_damping", 0.0, r"algo\.cg_damping must be > 0"),
        ("max_backtracks", 0, r"algo\.max_backtracks must be >= 1"),
        ("backtrack_coef", 1.0, r"algo\.backtrack_coef must be in \(0, 1\)"),
        ("value_learning_rate", -1e-3, r"algo\.value_learning_rate must be > 0"),
        ("value_epochs", 0, r"algo\.value_epochs must be >= 1"),
    ],
)
def test_trpo_config_rejects(field, value, pattern):
    cfg = C.to_train_config(compose_config(["algo=trpo"]))
    with pytest.raises(C.ConfigError, match=pattern):
        C.validate(dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, **{field: value})))


# ----------------------------------------------------------------------------------------------
# Conjugate gradient
# ----------------------------------------------------------------------------------------------


def _spd(n: int, seed: int = 0) -> np.ndarray:
    m = np.random.default_rng(seed).normal(size=(n, n))
    return m @ m.T + 0.5 * np.eye(n)


def test_conjugate_gradient_matches_numpy_solve():
    a = _spd(6)
    b = np.random.default_rng(1).normal(size=6)
    a32 = jnp.asarray(a, jnp.float32)
    x, residual = jax.jit(lambda b: trpo.conjugate_gradient(lambda v: a32 @ v, b, 30, 1e-4))(jnp.asarray(b, jnp.float32))
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-3, atol=1e-4)
    assert residual <= 1e-4
    np.testing.assert_allclose(residual, np.linalg.norm(b - a @ np.asarray(x, np.float64)), atol=1e-4)


def test_conjugate_gradient_one_iteration_is_steepest_descent():
    # One CG iteration from x = 0: x = (b.b / b.A.b) b, residual ||b - A x||.
    a, b = _spd(4, seed=2), np.array([1.0, -2.0, 0.5, 3.0])
    x, residual = trpo.conjugate_gradient(lambda v: jnp.asarray(a, jnp.float32) @ v, jnp.asarray(b, jnp.float32), 1, 0.0)
    expected = (b @ b) / (b @ a @ b) * b
    np.testing.assert_allclose(x, expected, rtol=1e-5)
    np.testing.assert_allclose(residual, np.linalg.norm(b - a @ expected), rtol=1e-4)


# ----------------------------------------------------------------------------------------------
# Fisher-vector product
# ----------------------------------------------------------------------------------------------


# Parameters of the 3 -> 5 -> (loc, scale) policy: 3*5+5, then 5*4+4 (state: loc and scale are
# outputs) or 5*2+2 + 2 (learned: loc is, the scale is one vector).
POLICY_SIZES = {"state": 44, "learned": 34}


@pytest.fixture(scope="module", params=sorted(POLICY_SIZES))
def tiny_policy(request):
    """A 3 -> 5 -> (loc, scale) policy of each `algo.policy_scale`, a fitted normaliser and 16 states."""
    nets = make_networks(OBS, ACT, (5,), (4,), request.param)
    params = nets.init(jax.random.PRNGKey(0))
    obs = 2.0 * jax.random.normal(jax.random.PRNGKey(1), (16, OBS)) + 1.0
    stats = norm.update(norm.init(OBS), obs)
    return nets, params, stats, obs, POLICY_SIZES[request.param]


def test_fisher_vector_product_matches_explicit_fisher(tiny_policy):
    nets, params, stats, obs, size = tiny_policy
    theta0, unravel = ravel_pytree(params.policy)
    old = nets.dist(params, stats, obs)
    kl_fn = lambda th: trpo.mean_kl(unravel(th), params, nets, stats, obs, old)
    fisher = np.asarray(jax.jit(jax.hessian(kl_fn))(theta0), np.float64)  # [size, size]
    assert fisher.shape == (theta0.size, theta0.size) == (size, size)
    # The Fisher of Gaussians, J^T diag(1/s^2 for loc, 2/s^2 for scale) J: the same matrix.
    jac = jax.jit(jax.jacobian(lambda th: jnp.concatenate(nets.dist(params.replace(policy=unravel(th)), stats, obs), -1)))(theta0)
    jac = np.asarray(jac, np.float64)  # [16, 2 * ACT, size]
    s = np.asarray(old[1], np.float64)
    m = np.concatenate([1 / s**2, 2 / s**2], -1)  # [16, 2 * ACT]
    np.testing.assert_allclose(fisher, np.einsum("nkp,nk,nkq->pq", jac, m, jac) / len(obs), rtol=1e-3, atol=1e-6)
    fvp = jax.jit(trpo.fisher_vector_product(kl_fn, theta0, 0.1))
    for seed in range(3):
        v = np.random.default_rng(seed).normal(size=theta0.size)
        np.testing.assert_allclose(fvp(jnp.asarray(v, jnp.float32)), fisher @ v + 0.1 * v, rtol=1e-4, atol=1e-5)


# ----------------------------------------------------------------------------------------------
# Line search on a hand-made problem: f(theta) = |theta|^2, KL = |theta - theta_old|^2 / 2
# ----------------------------------------------------------------------------------------------


def _quadratic_line_search(step, **kw):
    theta_old = jnp.array([1.0, 1.0])
    return trpo.line_search(
        lambda th: jnp.sum(th**2), lambda th: 0.5 * jnp.sum((th - theta_old) ** 2), theta_old, jnp.asarray(step), trpo_hyper(**kw)
    )


def test_line_search_accepts_the_first_step_inside_the_region_that_improves():
    # theta_old = (1, 1), f = 2, step (-4, -4), beta = 0.5:
    # k=0: (-3,-3) f 18, KL 16 -> no;  k=1: (-1,-1) f 2 (not < 2), KL 4 -> no;
    # k=2: (0, 0) f 0, KL 1 > 0.5 -> no;  k=3: (0.5, 0.5) f 0.5, KL 0.25 -> accept, 4 tried.
    accepted, theta, tried, kl, value, before = _quadratic_line_search([-4.0, -4.0], max_kl=0.5)
    assert bool(accepted) and int(tried) == 4
    np.testing.assert_allclose(theta, [0.5, 0.5])
    np.testing.assert_allclose((kl, value, before), (0.25, 0.5, 2.0))


def test_line_search_rejects_an_uphill_step():
    accepted, _, tried, _, _, _ = _quadratic_line_search([1.0, 1.0], max_kl=10.0, max_backtracks=4)
    assert not bool(accepted) and int(tried) == 4


# ----------------------------------------------------------------------------------------------
# One update on a synthetic batch
# ----------------------------------------------------------------------------------------------


def _np_log_normal(u, loc, scale):
    return np.sum(-0.5 * ((u - loc) / scale) ** 2 - np.log(scale) - 0.5 * np.log(2 * np.pi), -1)


def _np_kl(loc0, s0, loc1, s1):
    return np.mean(np.sum(np.log(s1 / s0) + (s0**2 + (loc0 - loc1) ** 2) / (2 * s1**2) - 0.5, -1))


def _np_objective(nets, params, stats, batch, demos, hp):
    """Eq. 3's surrogate with normalised advantages, minus the entropy bonus, plus lam-weighted
    demo NLL (Eq. 1-2), all in float64 numpy from the network's (loc, scale)."""
    f64 = lambda x: np.asarray(x, np.float64)
    loc, scale = map(f64, nets.dist(params, stats, batch.obs))
    adv = f64(batch.advantages)
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    ratio = np.exp(_np_log_normal(f64(batch.raw_action), loc, scale) - f64(batch.log_prob))
    entropy = np.mean(np.sum(0.5 + 0.5 * np.log(2 * np.pi) + np.log(scale), -1))
    env_loss = -np.mean(ratio * adv) - hp.entropy_cost * entropy
    if demos is None:
        return env_loss
    dloc, dscale = map(f64, nets.dist(params, stats, demos.obs))
    u = np.arctanh(np.clip(f64(demos.actions), -1 + 1e-6, 1 - 1e-6))
    log_det = np.sum(2.0 * (np.log(2.0) - u - np.logaddexp(0.0, -2.0 * u)), -1)
    demo_loss = np.mean(-f64(demos.weights) * (_np_log_normal(u, dloc, dscale) - log_det))
    return demo_loss + hp.lam * env_loss


def _np_total_kl(nets, old, new, stats, batch, demos):
    f64 = lambda x: np.asarray(x, np.float64)
    kl = _np_kl(*map(f64, nets.dist(old, stats, batch.obs)), *map(f64, nets.dist(new, stats, batch.obs)))
    if demos is not None:
        kl += _np_kl(*map(f64, nets.dist(old, stats, demos.obs)), *map(f64, nets.dist(new, stats, demos.obs)))
    return kl


@pytest.mark.parametrize(
    "with_demos, kl_on_demos", [(False, True), (True, True), (True, False)], ids=["rl", "lfnd", "lfnd_agent_states_kl"]
)
def test_update_stays_in_trust_region_and_improves(synthetic, with_demos, kl_on_demos):
    """The constrained KL is the agent states' plus, with `kl_on_demos`, the demo states'; with
    `kl_on_demos=False` (the paper's Eq. 3) the agent states' alone, though the step moves the
    policy on the demo states too."""
    nets, params, stats, batch, demos, optimizer, update = synthetic
    demos = demos if with_demos else None
    hp = trpo_hyper(kl_on_demos=kl_on_demos)
    new, _, m = update(params, optimizer.init(params.value), optimizer, nets, stats, hp, batch, demos, jax.random.PRNGKey(2))
    kl = _np_total_kl(nets, params, new, stats, batch, demos if kl_on_demos else None)
    assert 0 < kl <= hp.max_kl * (1 + KL_RTOL), kl
    np.testing.assert_allclose(m["kl"], kl, rtol=KL_RTOL)
    if not kl_on_demos:
        # Measured: 0.0069 on the agent's states + 0.0133 on the demo states: a step that the trust
        # region over both (kl_on_demos=True) would not have taken.
        both = _np_total_kl(nets, params, new, stats, batch, demos)
        assert both > hp.max_kl, (kl, both)
    before = _np_objective(nets, params, stats, batch, demos, hp)
    after = _np_objective(nets, new, stats, batch, demos, hp)
    assert after < before, (before, after)
    np.testing.assert_allclose(m["surrogate_improvement"], before - after, rtol=1e-3, atol=1e-6)
    assert m["line_search_accepted"] == 1 and 1 <= m["line_search_steps"] <= hp.max_backtracks
    assert np.isfinite(m["cg_residual"]) and m["cg_residual"] >= 0
    assert np.isfinite(m["loss_value"]) and (m["loss_demo"] > 0) == with_demos
    # The critic moved too, on its own optimizer.
    assert not all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(new.value), jax.tree.leaves(params.value)))


@pytest.mark.parametrize("with_demos", [False, True], ids=["rl", "lfnd"])
def test_failed_line_search_keeps_policy_bitwise(synthetic, with_demos):
    """beta = 1e-30: the step changes the zero-initialised biases by ~1e-15 but no network output
    in float32, so no candidate is strictly better and every one is rejected."""
    nets, params, stats, batch, demos, optimizer, update = synthetic
    hp, demos = trpo_hyper(max_kl=1e-30), demos if with_demos else None
    new, _, m = update(params, optimizer.init(params.value), optimizer, nets, stats, hp, batch, demos, jax.random.PRNGKey(2))
    assert m["line_search_accepted"] == 0 and m["line_search_steps"] == hp.max_backtracks
    assert m["kl"] == 0 and m["surrogate_improvement"] == 0
    for a, b in zip(jax.tree.leaves(new.policy), jax.tree.leaves(params.policy)):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert not all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(new.value), jax.tree.leaves(params.value)))


# ----------------------------------------------------------------------------------------------
# Training: jit(vmap(train_fn)) over 2 seeds, and learning on the cartpole
# ----------------------------------------------------------------------------------------------

# 4e4 steps = 125 iterations of 320 steps (rounded up to 8 evals x 16 = 128 iterations).
LEARN = PENDULUM + ["algo=trpo", "num_timesteps=4e4", "size.num_evals=8"]
TRPO_METRICS = ("kl", "line_search_steps", "line_search_accepted", "cg_residual", "surrogate_improvement")
PPO_METRICS = ("loss_total", "loss_policy", "loss_value", "loss_entropy", "loss_demo", "approx_kl")


def _train(cfg, env, demos=None):
    train_fn = jax.jit(jax.vmap(make_train_fn(cfg, env, demos)))
    _, metrics = train_fn(jax.random.split(jax.random.key(0), 2))
    return jax.device_get(metrics)


@pytest.fixture(scope="module")
def trpo_runs(pendulum_env, noisy_demos):
    """TRPO and LfND-TRPO (50%-noisy demos), 2 seeds each in one program."""
    return {
        "rl": _train(compose_config(LEARN + ["method=rl"]), pendulum_env),
        "lfnd": _train(compose_config(LEARN + ["method=lfnd"]), pendulum_env, noisy_demos),
    }


@pytest.fixture(scope="module")
def random_return(pendulum_env):
    uniform = lambda obs, k: jax.random.uniform(k, (1,), minval=-1, maxval=1)
    return float(collect(pendulum_env, uniform, jax.random.PRNGKey(3), 8, 1000).returns().mean())


@pytest.mark.parametrize("method", ["rl", "lfnd"])
def test_vmapped_trpo_runs_two_seeds(trpo_runs, method):
    metrics = trpo_runs[method]
    it = metrics["iteration"]
    assert metrics["eval"]["eval_return"].shape == (2, 8)
    for name in TRPO_METRICS + PPO_METRICS:
        assert it[name].shape == (2, 128) and np.isfinite(it[name]).all(), name
    assert not np.array_equal(it["loss_total"][0], it["loss_total"][1])
    # The accepted step's KL is the float32 value the line search compared with beta.
    assert (it["kl"] <= 0.01).all() and it["kl"].max() > 0.005
    assert ((it["line_search_steps"] >= 1) & (it["line_search_steps"] <= 10)).all()
    assert it["line_search_accepted"].mean() > 0.9


@pytest.mark.parametrize("method", ["rl", "lfnd"])
def test_trpo_learns_cartpole(trpo_runs, random_return, method):
    curves = trpo_runs[method]["eval"]["eval_return"]
    best = curves.max(axis=1)
    assert random_return < 30
    # Each seed balances the pole for hundreds of steps at some evaluation. Measured on the
    # cartpole: 1000 (the episode limit) for 2 of 2 seeds of each method, from evaluation 2 of 8; random: 4.
    assert (best > 10 * random_return).all(), (curves, random_return)
    assert (best > 500).all() and best.mean() > 900, curves
    if method == "lfnd":
        # Clean trajectories get the larger mean weights (AUROC 1) at almost every iteration.
        assert trpo_runs[method]["iteration"]["demo_auroc"].mean() > 0.95


def test_one_trpo_iteration_is_one_xla_program(pendulum_env, noisy_demos):
    """Rollout, demo weights, CG, line search and the critic's epochs: one executable, compiled once."""
    trainer = make_trainer(compose_config(PENDULUM + ["algo=trpo", "method=lfnd"]), pendulum_env, noisy_demos)
    state = jax.jit(trainer.init)(jax.random.key(0), trainer.demos)
    first, total = compiles_of_two_iterations(trainer, state)
    assert first == 1, "the first iteration must compile exactly one program"
    assert total == 1, "the second iteration must not compile anything"
