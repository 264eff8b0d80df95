"""Unit tests of lfnd_jax's pure pieces against hand-computed values and invariants.

Every expected number is written out (with its arithmetic in a comment) or computed with plain
Python / numpy, never with the function under test. No environments, no training.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import ppo_hyper, trpo_hyper

from lfnd_jax import config as C
from lfnd_jax import demos as D
from lfnd_jax import distributions as dist
from lfnd_jax import losses
from lfnd_jax import normalize as norm
from lfnd_jax.config import ConfigError
from lfnd_jax.demos import DemoError
from lfnd_jax.rollout import gae
from lfnd_jax.weighting import auroc, bootstrap_truncated, demo_weights, trajectory_means, unit_mean, weight_spec

F32 = dict(rtol=1e-5, atol=1e-6)

# ----------------------------------------------------------------------------------------------
# 1. demo_weights (Eqs. 5-7)
# ----------------------------------------------------------------------------------------------

# gains g = Q - V (v = 0 so g = q)
GAINS = [-5.0, -1e-3, 0.0, 0.5, 1.0, 2.0, 25.0]


def _w(form, delta=10.0, gains=GAINS):
    q = jnp.asarray(gains, jnp.float32)
    return np.asarray(demo_weights(q, jnp.zeros_like(q), form, delta))


def test_one_zero_weights():
    # Eq. 5: 1{g >= 0}; g = 0 counts as 1.
    np.testing.assert_array_equal(_w("one_zero"), [0, 0, 1, 1, 1, 1, 1])


@pytest.mark.parametrize(
    "delta, expected",
    [
        # max(g / 10, 0): 0, 0, 0, 0.05, 0.1, 0.2, 2.5 (no upper cap)
        (10.0, [0, 0, 0, 0.05, 0.1, 0.2, 2.5]),
        # max(g / 20, 0): 0, 0, 0, 0.025, 0.05, 0.1, 1.25
        (20.0, [0, 0, 0, 0.025, 0.05, 0.1, 1.25]),
    ],
)
def test_linear_weights(delta, expected):
    np.testing.assert_allclose(_w("linear", delta), expected, **F32)


@pytest.mark.parametrize("delta", [10.0, 20.0])
def test_log_weights(delta):
    # log(max(g, 1)): g <= 1 -> log 1 = 0; g = 2 -> 0.693147; g = 25 -> 3.218876. delta unused.
    np.testing.assert_allclose(
        _w("log", delta), [0, 0, 0, 0, 0, 0.6931472, 3.2188758], **F32
    )


@pytest.mark.parametrize("delta", [10.0, 20.0])
def test_uniform_weights(delta):
    np.testing.assert_array_equal(_w("uniform", delta), np.ones(7))


def test_weights_use_q_minus_v():
    # q = [3, 3, 3], v = [1, 3, 5] -> g = [2, 0, -2]
    q = jnp.asarray([3.0, 3.0, 3.0])
    v = jnp.asarray([1.0, 3.0, 5.0])
    np.testing.assert_array_equal(demo_weights(q, v, "one_zero"), [1, 1, 0])
    np.testing.assert_allclose(demo_weights(q, v, "linear", 10.0), [0.2, 0, 0], **F32)
    np.testing.assert_allclose(demo_weights(q, v, "log"), [math.log(2), 0, 0], **F32)


def test_unit_mean_weights_keep_the_ranking_at_mean_one_over_the_valid_instances():
    """`method.unit_mean_weights`: w = [0, 2, 6 | 40 padding] has valid mean 8/3, so [0, 0.75,
    2.25]; the padding's weight is divided alike (the demo loss masks it); all-zero stays 0."""
    w = jnp.asarray([0.0, 2.0, 6.0, 40.0])
    valid = jnp.asarray([True, True, True, False])
    np.testing.assert_allclose(unit_mean(w, valid), [0.0, 0.75, 2.25, 15.0], **F32)
    np.testing.assert_array_equal(unit_mean(jnp.zeros(3), jnp.ones(3, bool)), [0.0, 0.0, 0.0])


@pytest.mark.parametrize("form", ["one_zero", "linear", "log", "uniform"])
def test_weights_carry_no_gradient(form):
    q = jnp.asarray(GAINS, jnp.float32) + 3.0
    v = jnp.full_like(q, 1.5)  # g = GAINS + 1.5: linear and log are non-constant here
    gv = jax.grad(lambda v: jnp.sum(demo_weights(q, v, form, 10.0)))(v)
    gq = jax.grad(lambda q: jnp.sum(demo_weights(q, v, form, 10.0)))(q)
    np.testing.assert_array_equal(gv, np.zeros(7))
    np.testing.assert_array_equal(gq, np.zeros(7))


def test_weightings_as_data_match_their_names_under_vmap():
    """A `WeightSpec` (form index and delta as arrays) gives each named form's weights, also
    when several specs are `vmap`-ed in one program (how a sweep trains weightings together)."""
    forms, deltas = ["one_zero", "linear", "linear", "log", "uniform"], [10.0, 10.0, 20.0, 10.0, 10.0]
    specs = jax.tree.map(lambda *x: jnp.stack(x), *[weight_spec(f, d) for f, d in zip(forms, deltas)])
    q = jnp.asarray(GAINS, jnp.float32)
    batched = jax.jit(jax.vmap(lambda s: demo_weights(q, jnp.zeros_like(q), s.form, s.delta)))(specs)
    for row, form, delta in zip(np.asarray(batched), forms, deltas):
        np.testing.assert_allclose(row, _w(form, delta), **F32)


def test_truncated_demos_bootstrap_q_from_the_critic_by_hand():
    """Trajectory A (3 steps, r = 1, 2, 3) ran to the episode length 3, B (r = 5, 6) ended at
    step 2; gamma = 0.5. Q_A = [2.75, 3.5, 3], Q_B = [8, 6]. A's last reward gives way to
    V(s_2) = 30: Q_A + 0.5^(2-j) (30 - 3) = [9.5, 17, 30]; B and the padding keep their Q."""
    demos = D.Demonstrations.from_arrays(
        [np.zeros((3, 2)), np.ones((2, 2))], [np.zeros((3, 1)), np.zeros((2, 1))], [np.array([1.0, 2, 3]), np.array([5.0, 6])]
    )
    inst = D.instances(demos, 0.5, episode_length=3)
    np.testing.assert_array_equal(inst.steps_left, [2, 1, 0, 1, 0, 0])
    np.testing.assert_array_equal(inst.truncated, [True, False])
    np.testing.assert_allclose(inst.q, [2.75, 3.5, 3, 8, 6, 0], **F32)
    v = jnp.asarray([10.0, 20, 30, 40, 50, 60])
    q = bootstrap_truncated(inst, v, 0.5)
    np.testing.assert_allclose(q, [9.5, 17, 30, 8, 6, 0], **F32)
    assert not np.asarray(D.instances(demos, 0.5).truncated).any()  # no episode length: none is cut


def test_unknown_weighting_raises():
    q = jnp.zeros(3)
    with pytest.raises(ConfigError, match=r"bogus.*one_zero, linear, log, uniform"):
        demo_weights(q, q, "bogus")


# ----------------------------------------------------------------------------------------------
# 2. auroc, trajectory_means
# ----------------------------------------------------------------------------------------------


def test_auroc_perfect_reversed_ties():
    pos = np.array([True, True, False, False])
    assert float(auroc(jnp.asarray([0.9, 0.8, 0.1, 0.2]), pos)) == 1.0
    assert float(auroc(jnp.asarray([0.1, 0.2, 0.9, 0.8]), pos)) == 0.0
    assert float(auroc(jnp.asarray([0.5, 0.5, 0.5, 0.5]), pos)) == 0.5


def test_auroc_mixed():
    # pos scores [0.9, 0.4], neg [0.6, 0.4, 0.1]; pairs: 0.9 beats all 3 (3);
    # 0.4 vs 0.6 -> 0, vs 0.4 -> 1/2, vs 0.1 -> 1 (1.5); total 4.5 / 6 = 0.75
    scores = jnp.asarray([0.9, 0.4, 0.6, 0.4, 0.1])
    positive = np.array([True, True, False, False, False])
    np.testing.assert_allclose(float(auroc(scores, positive)), 0.75, **F32)


def test_auroc_jittable_in_scores():
    positive = np.array([True, False, True])
    f = jax.jit(lambda s: auroc(s, positive))
    # pos [3, 1], neg [2]: 3 > 2 (1), 1 < 2 (0) -> 0.5
    np.testing.assert_allclose(float(f(jnp.asarray([3.0, 2.0, 1.0]))), 0.5)


@pytest.mark.parametrize("positive", [[True, True, True], [False, False, False]])
def test_auroc_nan_when_a_class_is_empty(positive):
    assert np.isnan(float(auroc(jnp.asarray([0.1, 0.2, 0.3]), np.array(positive))))


def test_trajectory_means():
    # traj 0: (1 + 2) / 2 = 1.5; traj 1: 3; traj 2: (4 + 5) / 2 = 4.5; traj 3: no instances -> 0
    w = jnp.asarray([1.0, 2.0, 3.0, 4.0, 5.0])
    idx = np.array([0, 0, 1, 2, 2])
    np.testing.assert_allclose(trajectory_means(w, idx, 4), [1.5, 3.0, 4.5, 0.0], **F32)


# ----------------------------------------------------------------------------------------------
# 3. returns_to_go
# ----------------------------------------------------------------------------------------------

RAGGED_REWARDS = np.array(
    [[1.0, 2.0, 3.0, 99.0], [5.0, -77.0, 123.0, 4.0], [1.0, 1.0, 1.0, 1.0]], np.float32
)
RAGGED_LENGTHS = np.array([3, 1, 4], np.int32)


def test_returns_to_go_gamma_1():
    # row 0: [1+2+3, 2+3, 3, pad] ; row 1: [5, pad...] ; row 2: [4, 3, 2, 1]
    rtg = D.returns_to_go(RAGGED_REWARDS, RAGGED_LENGTHS, 1.0)
    np.testing.assert_allclose(rtg, [[6, 5, 3, 0], [5, 0, 0, 0], [4, 3, 2, 1]], **F32)


def test_returns_to_go_gamma_09():
    # row 0: t2 = 3; t1 = 2 + .9*3 = 4.7; t0 = 1 + .9*4.7 = 5.23
    # row 1: t0 = 5 (padding -77, 123, 4 ignored)
    # row 2: t3 = 1; t2 = 1.9; t1 = 2.71; t0 = 3.439
    rtg = D.returns_to_go(RAGGED_REWARDS, RAGGED_LENGTHS, 0.9)
    np.testing.assert_allclose(
        rtg, [[5.23, 4.7, 3.0, 0], [5.0, 0, 0, 0], [3.439, 2.71, 1.9, 1.0]], **F32
    )


def test_returns_to_go_ignores_nonfinite_padding():
    r = RAGGED_REWARDS.copy()
    r[0, 3], r[1, 1], r[1, 2] = np.nan, np.inf, -np.inf
    rtg = np.asarray(D.returns_to_go(r, RAGGED_LENGTHS, 0.9))
    np.testing.assert_allclose(rtg[:2], [[5.23, 4.7, 3.0, 0], [5.0, 0, 0, 0]], **F32)


# ----------------------------------------------------------------------------------------------
# 4. GAE
# ----------------------------------------------------------------------------------------------

# T = 3, B = 3. Column 0: termination at t = 1; column 1: the same step as a truncation;
# column 2: no episode end. next_values[1] = 4 is V of the state step 1 reached (the final
# state), different from values[2] = 1.5 (the reset state).
G_R = np.array([[1.0] * 3, [2.0] * 3, [3.0] * 3], np.float32)
G_V = np.array([[0.5] * 3, [1.0] * 3, [1.5] * 3], np.float32)
G_NV = np.array([[1.0] * 3, [4.0] * 3, [2.0] * 3], np.float32)
G_DONE = np.array([[0, 0, 0], [1, 1, 0], [0, 0, 0]], np.float32)
G_TRUNC = np.array([[0, 0, 0], [0, 1, 0], [0, 0, 0]], np.float32)

# gamma = 0.9. deltas:
#   t2 (all columns): 3 + .9*2 - 1.5 = 3.3
#   t1 terminated:    2 + 0 - 1 = 1.0
#   t1 otherwise:     2 + .9*4 - 1 = 4.6
#   t0 (all):         1 + .9*1 - 0.5 = 1.4
# gl = gamma*lam.  col0: A2 = 3.3, A1 = 1.0 (cut), A0 = 1.4 + gl*1.0
#                  col1: A2 = 3.3, A1 = 4.6 (cut), A0 = 1.4 + gl*4.6
#                  col2: A2 = 3.3, A1 = 4.6 + gl*3.3, A0 = 1.4 + gl*A1
GAE_CASES = {
    # gl = 0.9: col0 A0 = 2.3; col1 A0 = 1.4 + 4.14 = 5.54;
    #           col2 A1 = 4.6 + 2.97 = 7.57, A0 = 1.4 + 6.813 = 8.213
    1.0: [[2.3, 5.54, 8.213], [1.0, 4.6, 7.57], [3.3, 3.3, 3.3]],
    # gl = 0.81: col0 A0 = 2.21; col1 A0 = 1.4 + 3.726 = 5.126;
    #            col2 A1 = 4.6 + 2.673 = 7.273, A0 = 1.4 + 5.89113 = 7.29113
    0.9: [[2.21, 5.126, 7.29113], [1.0, 4.6, 7.273], [3.3, 3.3, 3.3]],
}


@pytest.mark.parametrize("lam", [1.0, 0.9])
def test_gae_termination_vs_truncation(lam):
    adv, targets = gae(*(jnp.asarray(x) for x in (G_R, G_V, G_NV, G_DONE, G_TRUNC)), 0.9, lam)
    expected = np.array(GAE_CASES[lam])
    np.testing.assert_allclose(adv, expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(targets, expected + G_V, rtol=1e-5, atol=1e-5)


def test_gae_lam0_is_one_step_td():
    # lam = 0: A_t = delta_t -> [[1.4]*3, [1.0, 4.6, 4.6], [3.3]*3]
    adv, _ = gae(*(jnp.asarray(x) for x in (G_R, G_V, G_NV, G_DONE, G_TRUNC)), 0.9, 0.0)
    np.testing.assert_allclose(adv, [[1.4] * 3, [1.0, 4.6, 4.6], [3.3] * 3], rtol=1e-5, atol=1e-5)


# ----------------------------------------------------------------------------------------------
# 5. PPO clip loss
# ----------------------------------------------------------------------------------------------

# eps = 0.2. (ratio, advantage):                    surrogate min(rA, clip(r)A)   grad of -mean
#  0: (1.1, +1)  inside                              1.1                          -1.1/6
#  1: (1.5, +1)  above, moved with A (clipped)       min(1.5, 1.2) = 1.2          0
#  2: (0.5, -1)  below, moved with A (clipped)       min(-0.5, -0.8) = -0.8       0
#  3: (0.5, +1)  below, against A (not clipped)      min(0.5, 0.8) = 0.5          -0.5/6
#  4: (1.5, -1)  above, against A (not clipped)      min(-1.5, -1.2) = -1.5       +1.5/6
#  5: (0.9, -2)  inside                              -1.8                         +1.8/6
# loss = -(1.1 + 1.2 - 0.8 + 0.5 - 1.5 - 1.8) / 6 = 1.3 / 6
PPO_RATIO = np.array([1.1, 1.5, 0.5, 0.5, 1.5, 0.9])
PPO_ADV = np.array([1.0, 1.0, -1.0, 1.0, -1.0, -2.0], np.float32)


def _ppo(log_prob):
    return losses.ppo_clip_loss(log_prob, jnp.zeros(6), jnp.asarray(PPO_ADV), 0.2)


def test_ppo_clip_loss_values():
    loss, clip_frac, approx_kl = _ppo(jnp.asarray(np.log(PPO_RATIO), jnp.float32))
    np.testing.assert_allclose(float(loss), 1.3 / 6, **F32)
    # |r - 1| > 0.2 for samples 1-4
    np.testing.assert_allclose(float(clip_frac), 4 / 6, **F32)
    # k3 estimator of KL(old || new): mean(r - 1 - log r), numpy float64
    np.testing.assert_allclose(float(approx_kl), np.mean(PPO_RATIO - 1 - np.log(PPO_RATIO)), rtol=1e-5)


def test_ppo_clip_loss_gradient():
    # d(-mean(r A))/d log_prob = -r A / 6 where unclipped, 0 where clipped
    grad = jax.grad(lambda lp: _ppo(lp)[0])(jnp.asarray(np.log(PPO_RATIO), jnp.float32))
    expected = np.array([-1.1, 0.0, 0.0, -0.5, 1.5, 1.8]) / 6
    np.testing.assert_allclose(grad, expected, rtol=1e-5, atol=1e-7)
    assert grad[1] == 0.0 and grad[2] == 0.0


def test_ppo_clip_loss_at_ratio_one_is_minus_mean_advantage():
    loss, clip_frac, approx_kl = _ppo(jnp.zeros(6))
    # -mean(A) = -(1 + 1 - 1 + 1 - 1 - 2) / 6 = 1/6
    np.testing.assert_allclose(float(loss), 1 / 6, **F32)
    assert float(clip_frac) == 0.0 and float(approx_kl) == 0.0


def test_ppo_joint_loss_one_policy_pass_is_the_sum_of_its_parts(synthetic):
    """`ppo.loss_fn` runs the policy once over the agent's and the demo minibatch together; its
    value and gradient must still be Eq. 1's sum: the loss without demos plus Eq. 2's weighted
    NLL from a separate policy pass over the demo states."""
    from lfnd_jax.algos import ppo

    nets, params, stats, batch, demos, _, _ = synthetic
    hp = ppo_hyper(lam=0.7)

    def separate_demo_loss(p):
        loc, scale = nets.dist(p, stats, demos.obs)
        return losses.bc_loss(dist.log_prob(demos.actions, loc, scale), demos.weights, demos.valid)

    (fused, metrics), g_fused = jax.value_and_grad(ppo.loss_fn, has_aux=True)(params, nets, stats, hp, batch, demos)
    (without, _), g_without = jax.value_and_grad(ppo.loss_fn, has_aux=True)(params, nets, stats, hp, batch, None)
    demo_loss, g_demo = jax.value_and_grad(separate_demo_loss)(params)
    np.testing.assert_allclose(fused, without + demo_loss, **F32)
    np.testing.assert_allclose(metrics["loss_demo"], demo_loss, **F32)
    for a, b, c in zip(*(jax.tree.leaves(g) for g in (g_fused, g_without, g_demo))):
        # One fused reduction vs two separate ones: float32 rounding scales with the parts' size.
        scale = max(1.0, float(np.abs(b).max()), float(np.abs(c).max()))
        np.testing.assert_allclose(a, b + c, rtol=1e-5, atol=2e-6 * scale)


@pytest.mark.parametrize("algo", ["ppo", "trpo"])
@pytest.mark.parametrize("fits_scale", [True, False])
def test_demo_term_reaches_the_policy_scale_only_if_it_fits_scale(synthetic, algo, fits_scale):
    """`method.demo_fits_scale`: on (the paper's Eq. 2 as written), the demo NLL's gradient moves
    the learned scale vector; off, the objective's scale gradient is the RL term's alone, while
    its value and the first layer's gradient still carry the demo term."""
    from lfnd_jax.algos import ppo, trpo

    nets, params, stats, batch, demos, _, _ = synthetic
    if algo == "ppo":
        hp = ppo_hyper(demo_fits_scale=fits_scale)
        objective = lambda p, d: ppo.loss_fn(p, nets, stats, hp, batch, d)
    else:
        hp = trpo_hyper(demo_fits_scale=fits_scale)
        objective = lambda p, d: trpo.policy_objective(p.policy, p, nets, stats, hp, batch, batch.advantages, d)
    (with_demos, _), g_with = jax.value_and_grad(objective, has_aux=True)(params, demos)
    (without, _), g_without = jax.value_and_grad(objective, has_aux=True)(params, None)
    scale_with, scale_without = (g.policy["params"]["constant_outputs"] for g in (g_with, g_without))
    assert float(with_demos) != float(without)
    assert fits_scale == (not np.allclose(scale_with, scale_without, rtol=1e-6, atol=1e-7))
    kernel_with, kernel_without = (g.policy["params"]["Dense_0"]["kernel"] for g in (g_with, g_without))
    assert not np.allclose(kernel_with, kernel_without)


# ----------------------------------------------------------------------------------------------
# 6. distributions
# ----------------------------------------------------------------------------------------------


def _np_normal_logpdf(u, loc, scale):
    return -0.5 * ((u - loc) / scale) ** 2 - np.log(scale) - 0.5 * np.log(2 * np.pi)


def test_normal_log_prob():
    u, loc, scale = np.array([0.3, -1.0]), np.array([0.0, 0.5]), np.array([1.0, 2.0])
    expected = _np_normal_logpdf(u, loc, scale).sum()
    np.testing.assert_allclose(float(dist.normal_log_prob(jnp.asarray(u), jnp.asarray(loc), jnp.asarray(scale))), expected, **F32)


def test_tanh_log_prob_matches_hand_formula():
    a = np.array([[-0.5, 0.3, 0.9], [0.0, -0.99, 0.7]])
    loc = np.array([[0.1, -0.2, 1.0], [0.0, -1.5, 0.3]])
    scale = np.array([[0.5, 1.0, 2.0], [1.0, 0.3, 0.8]])
    u = np.arctanh(a)
    expected = (_np_normal_logpdf(u, loc, scale) - np.log(1 - a**2)).sum(-1)
    got = dist.log_prob(*(jnp.asarray(x, jnp.float32) for x in (a, loc, scale)))
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("edge", [1.0, -1.0])
def test_tanh_log_prob_at_action_bounds_is_finite(edge):
    a = jnp.asarray([edge, 0.0], jnp.float32)
    loc, scale = jnp.asarray([0.0, 0.0]), jnp.asarray([1.0, 1.0])
    lp = dist.log_prob(a, loc, scale)
    assert np.isfinite(float(lp))
    # clipped to +-(1 - eps) in float32, then the hand formula in float64
    ac = float(np.float32(1.0 - dist.ACTION_CLIP_EPS)) * np.sign(edge)
    uc = np.arctanh(ac)
    expected = _np_normal_logpdf(uc, 0.0, 1.0) - np.log1p(-(ac**2)) + _np_normal_logpdf(0.0, 0.0, 1.0)
    np.testing.assert_allclose(float(lp), expected, rtol=1e-3)
    g = jax.grad(lambda l: dist.log_prob(a, l, scale))(loc)
    assert np.isfinite(np.asarray(g)).all()


def test_demo_log_prob_without_fits_scale_stops_the_scale_gradient_only():
    a = jnp.asarray([[0.5, -0.2]], jnp.float32)
    loc, scale = jnp.asarray([[0.1, 0.3]], jnp.float32), jnp.asarray([[0.4, 1.5]], jnp.float32)
    grads = lambda f: jax.grad(lambda l, s: f(l, s).sum(), argnums=(0, 1))(loc, scale)
    g_loc, g_scale = grads(lambda l, s: dist.log_prob(a, l, s))
    for fits_scale in (True, False):
        value = dist.demo_log_prob(a, loc, scale, fits_scale)
        np.testing.assert_array_equal(value, dist.log_prob(a, loc, scale))
        got_loc, got_scale = grads(lambda l, s: dist.demo_log_prob(a, l, s, fits_scale))
        np.testing.assert_array_equal(got_loc, g_loc)
        np.testing.assert_array_equal(got_scale, g_scale if fits_scale else np.zeros_like(g_scale))


def test_tanh_log_det_jacobian():
    u = np.array([-3.0, -0.5, 0.0, 1.0, 2.5])
    got = [float(dist.tanh_log_det_jacobian(jnp.asarray([x], jnp.float32))) for x in u]
    np.testing.assert_allclose(got, np.log(1 - np.tanh(u) ** 2), rtol=1e-5, atol=1e-5)
    # summed over the last axis
    np.testing.assert_allclose(
        float(dist.tanh_log_det_jacobian(jnp.asarray(u, jnp.float32))), np.log(1 - np.tanh(u) ** 2).sum(), rtol=1e-5
    )


@pytest.mark.parametrize("u", [30.0, -30.0])
def test_tanh_log_det_jacobian_large_u_is_finite(u):
    got = float(dist.tanh_log_det_jacobian(jnp.asarray([u], jnp.float32)))
    # log sech^2(30) = -2 log cosh 30 = -2 (30 - log 2 + log(1 + e^-60)) = -58.6137
    assert np.isfinite(got)
    np.testing.assert_allclose(got, -2 * (30 - math.log(2)), rtol=1e-6)


def test_kl_identical_is_zero_and_hand_case():
    loc, scale = jnp.asarray([0.3, -1.0]), jnp.asarray([0.5, 2.0])
    np.testing.assert_allclose(float(dist.kl(loc, scale, loc, scale)), 0.0, atol=1e-6)
    # 1-D: KL(N(0,1) || N(1,2)) = log(2/1) + (1 + 1) / (2*4) - 1/2 = 0.693147 + 0.25 - 0.5
    one_d = float(dist.kl(jnp.asarray([0.0]), jnp.asarray([1.0]), jnp.asarray([1.0]), jnp.asarray([2.0])))
    np.testing.assert_allclose(one_d, math.log(2) - 0.25, **F32)
    # summed over dims: second dim identical adds 0
    two_d = float(dist.kl(jnp.asarray([0.0, 5.0]), jnp.asarray([1.0, 3.0]), jnp.asarray([1.0, 5.0]), jnp.asarray([2.0, 3.0])))
    np.testing.assert_allclose(two_d, math.log(2) - 0.25, **F32)


def test_entropy():
    # sum over dims of 0.5 + 0.5 log(2 pi) + log sigma, sigma = [1, 2]
    expected = 2 * (0.5 + 0.5 * math.log(2 * math.pi)) + math.log(2.0)
    np.testing.assert_allclose(float(dist.entropy(jnp.asarray([1.0, 2.0]))), expected, **F32)


def test_loc_scale():
    loc, scale = dist.loc_scale(jnp.asarray([[0.5, -1.0, 0.0, 2.0]]))
    np.testing.assert_allclose(loc, [[0.5, -1.0]])
    # softplus(0) = log 2, softplus(2) = log(1 + e^2); + MIN_STD = 1e-3
    np.testing.assert_allclose(scale, [[math.log(2) + 1e-3, math.log1p(math.e**2) + 1e-3]], **F32)
    assert dist.MIN_STD == 1e-3
    # very negative logits still give scale >= MIN_STD
    _, small = dist.loc_scale(jnp.asarray([0.0, -100.0]))
    assert float(small[0]) >= dist.MIN_STD


def test_learned_policy_scale_is_one_vector_for_every_state():
    from lfnd_jax.networks import policy_mlp

    state_net, learned_net = policy_mlp((8,), 2, "state"), policy_mlp((8,), 2, "learned")
    obs = jnp.asarray([[0.0, 0.0, 0.0], [30.0, -30.0, 5.0]])  # the second far outside any statistics
    p_state, p_learned = state_net.init(jax.random.key(0), obs), learned_net.init(jax.random.key(0), obs)
    # the learned kind has the state kind's layers (its last one half as wide) plus the vector
    assert set(p_learned["params"]) == set(p_state["params"]) | {"constant_outputs"}
    assert p_learned["params"]["Dense_1"]["kernel"].shape == (8, 2) and p_state["params"]["Dense_1"]["kernel"].shape == (8, 4)
    loc, scale = dist.loc_scale(learned_net.apply(p_learned, obs))
    assert loc.shape == scale.shape == (2, 2) and float(jnp.abs(loc[0] - loc[1]).max()) > 0
    np.testing.assert_allclose(scale, np.full((2, 2), math.log(2) + dist.MIN_STD), **F32)  # softplus(0) + MIN_STD
    with pytest.raises(ValueError, match="unknown policy scale 'tanh'; valid: learned, state"):
        policy_mlp((8,), 2, "tanh")


def test_policy_file_keeps_the_policy_scale(tmp_path):
    from lfnd_jax.networks import policy_mlp
    from lfnd_jax.policy_io import load_policy, save_policy

    net = policy_mlp((8,), 2, "learned")
    params = net.init(jax.random.key(1), jnp.zeros((1, 3)))
    params["params"]["constant_outputs"] = jnp.asarray([0.5, -2.0])
    stats = norm.update(norm.init(3), jnp.asarray([[1.0, 2.0, 3.0], [0.0, 1.0, -1.0]]))
    path = save_policy(tmp_path / "p.msgpack", params, stats, dict(obs_size=3, action_size=2, hidden_sizes=[8], policy_scale="learned"))
    policy, obs = load_policy(path), jnp.asarray([[0.3, -0.2, 4.0]])
    expected = dist.loc_scale(net.apply(params, norm.normalize(stats, obs)))
    for got, want in zip(policy.dist(obs), expected):
        np.testing.assert_allclose(got, want, **F32)


# ----------------------------------------------------------------------------------------------
# 7. bc_loss, joint_loss, value_loss
# ----------------------------------------------------------------------------------------------


def test_bc_loss_is_normalised_weighted_nll():
    # -w * logp = [1, 1, 0, -6] -> mean = -4 / 4 = -1
    logp = jnp.asarray([-1.0, -2.0, -0.5, 3.0])
    w = jnp.asarray([1.0, 0.5, 0.0, 2.0])
    np.testing.assert_allclose(float(losses.bc_loss(logp, w)), -1.0, **F32)


def test_bc_loss_with_zero_weights_has_zero_gradient():
    actions = jnp.asarray([[0.5, -0.2], [0.9, 0.1], [-1.0, 1.0]])
    loc = jnp.asarray([[0.1, 0.2], [-0.3, 0.0], [0.5, 0.5]])
    scale = jnp.full((3, 2), 0.7)

    def f(loc, scale):
        return losses.bc_loss(dist.log_prob(actions, loc, scale), jnp.zeros(3))

    gl, gs = jax.grad(f, argnums=(0, 1))(loc, scale)
    np.testing.assert_array_equal(gl, np.zeros((3, 2)))
    np.testing.assert_array_equal(gs, np.zeros((3, 2)))
    # and w.r.t. the log-probs themselves
    np.testing.assert_array_equal(jax.grad(lambda lp: losses.bc_loss(lp, jnp.zeros(3)))(jnp.ones(3)), np.zeros(3))


def test_joint_and_value_loss():
    # Eq. 1: l_d + lam * l_e = 2 + 0.5 * 3 = 3.5
    np.testing.assert_allclose(float(losses.joint_loss(jnp.asarray(2.0), jnp.asarray(3.0), 0.5)), 3.5)
    # 0.5 * mean([0, 4, 4]) = 4/3
    v = losses.value_loss(jnp.asarray([1.0, 2.0, 3.0]), jnp.asarray([1.0, 0.0, 5.0]))
    np.testing.assert_allclose(float(v), 4 / 3, **F32)


# ----------------------------------------------------------------------------------------------
# 8. normalize
# ----------------------------------------------------------------------------------------------


def test_running_stats_match_numpy_over_batches():
    rng = np.random.default_rng(0)
    batches = [
        rng.normal(3.0, 2.0, (5, 3)),
        rng.normal(-1.0, 0.5, (2, 4, 3)),  # leading dims flattened
        rng.normal(0.0, 10.0, (1, 3)),
    ]
    stats = norm.init(3)
    for b in batches:
        stats = norm.update(stats, jnp.asarray(b, jnp.float32))
    allx = np.concatenate([b.reshape(-1, 3) for b in batches])
    assert float(stats.count) == 5 + 8 + 1
    np.testing.assert_allclose(stats.mean, allx.mean(0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(stats.m2 / stats.count, allx.var(0), rtol=1e-4)
    np.testing.assert_allclose(norm.std(stats), allx.std(0), rtol=1e-4)
    x = rng.normal(size=(4, 3))
    np.testing.assert_allclose(
        norm.normalize(stats, jnp.asarray(x, jnp.float32)), (x - allx.mean(0)) / allx.std(0), rtol=1e-4, atol=1e-4
    )


def test_normalize_with_zero_count_is_identity():
    x = jnp.asarray([[1.5, -2.0, 300.0]])
    np.testing.assert_array_equal(norm.normalize(norm.init(3), x), x)


# ----------------------------------------------------------------------------------------------
# 9. demos
# ----------------------------------------------------------------------------------------------


def _ragged():
    obs = [np.arange(6, dtype=np.float32).reshape(3, 2), np.array([[10.0, 11.0]]), np.ones((4, 2))]
    act = [np.full((3, 1), 0.5), np.array([[-1.0]]), np.full((4, 1), 0.25)]
    rew = [np.array([1.0, 2.0, 3.0]), np.array([5.0]), np.ones(4)]
    return obs, act, rew


def test_from_arrays_pads_ragged_lists():
    obs, act, rew = _ragged()
    d = D.Demonstrations.from_arrays(obs, act, rew, noisy=[False, True, False], meta={"env": "x"})
    np.testing.assert_array_equal(d.lengths, [3, 1, 4])
    assert d.lengths.dtype == np.int32
    assert d.observations.shape == (3, 4, 2) and d.observations.dtype == np.float32
    assert d.actions.shape == (3, 4, 1) and d.rewards.shape == (3, 4)
    np.testing.assert_array_equal(d.observations[0, :3], obs[0])
    np.testing.assert_array_equal(d.observations[0, 3], [0, 0])  # padding zeros
    np.testing.assert_array_equal(d.rewards, [[1, 2, 3, 0], [5, 0, 0, 0], [1, 1, 1, 1]])
    np.testing.assert_array_equal(d.noisy, [False, True, False])
    assert d.num_trajectories == 3
    np.testing.assert_allclose(d.returns(), [6.0, 5.0, 4.0])
    assert d.meta == {"env": "x"}


def test_from_arrays_padded_without_lengths_uses_full_T():
    d = D.Demonstrations.from_arrays(np.zeros((2, 5, 3)), np.zeros((2, 5, 1)), np.zeros((2, 5)))
    np.testing.assert_array_equal(d.lengths, [5, 5])


def test_from_arrays_validates():
    obs, act, rew = _ragged()
    act[2] = np.full((4, 1), 2.0)
    with pytest.raises(DemoError, match=r"from_arrays: field 'actions'.*\[-1, 1\]"):
        D.Demonstrations.from_arrays(obs, act, rew)


def test_save_load_round_trip(tmp_path):
    obs, act, rew = _ragged()
    d = D.Demonstrations.from_arrays(obs, act, rew, noisy=[False, True, False], meta={"env": "hopper", "n": 3})
    path = D.save_demos(d, tmp_path / "sub" / "set.npz")
    assert path.exists()
    e = D.load_demos(path, obs_size=2, action_size=1, max_length=4)
    for name in ("observations", "actions", "rewards", "lengths", "noisy"):
        np.testing.assert_array_equal(getattr(e, name), getattr(d, name))
        assert getattr(e, name).dtype == getattr(d, name).dtype
    assert e.meta == {"env": "hopper", "n": 3}
    # also by str path, and without noisy
    d2 = dataclasses.replace(d, noisy=None)
    D.save_demos(d2, tmp_path / "nonoisy.npz")
    assert D.load_demos(str(tmp_path / "nonoisy.npz")).noisy is None


def test_instances_flatten_valid_steps_then_pad():
    obs, act, rew = _ragged()
    d = D.Demonstrations.from_arrays(obs, act, rew, noisy=[False, True, False])
    inst = D.instances(d, 0.9)
    # N * T = 3 * 4 = 12 slots: the 8 valid instances first, in trajectory order, then 4 of padding
    assert inst.observations.shape == (12, 2) and inst.actions.shape == (12, 1) and inst.q.shape == (12,)
    np.testing.assert_array_equal(inst.valid, [True] * 8 + [False] * 4)
    assert int(inst.num_valid) == 8
    np.testing.assert_array_equal(inst.traj_index, [0, 0, 0, 1, 2, 2, 2, 2, 0, 0, 0, 0])
    np.testing.assert_array_equal(inst.observations, np.concatenate(obs + [np.zeros((4, 2))]))
    np.testing.assert_array_equal(inst.actions, np.concatenate(act + [np.zeros((4, 1))]))
    # q = returns-to-go at the valid steps (gamma 0.9), by hand, then 0:
    # traj 0 [5.23, 4.7, 3]; traj 1 [5]; traj 2 [3.439, 2.71, 1.9, 1]
    np.testing.assert_allclose(inst.q, [5.23, 4.7, 3.0, 5.0, 3.439, 2.71, 1.9, 1.0, 0, 0, 0, 0], **F32)
    assert inst.num_trajectories == 3
    np.testing.assert_array_equal(inst.noisy, [False, True, False])
    # no flags: all False (so the AUROC, with no noisy class, is NaN)
    np.testing.assert_array_equal(D.instances(dataclasses.replace(d, noisy=None), 0.9).noisy, [False] * 3)


# --- validation errors: build a valid dict, break one thing, save with np.savez, load ---------


def _valid_arrays():
    return dict(
        observations=np.zeros((2, 4, 3), np.float32),
        actions=np.zeros((2, 4, 2), np.float32),
        rewards=np.ones((2, 4), np.float32),
        lengths=np.array([4, 2], np.int32),
        noisy=np.array([False, True]),
        meta=np.asarray('{"env": "test"}'),
    )


def _save(tmp_path, name="bad.npz", **changes):
    arrays = _valid_arrays()
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    path = tmp_path / name
    np.savez(path, **arrays)
    return path


def test_valid_file_loads_with_nonfinite_padding(tmp_path):
    obs = np.zeros((2, 4, 3), np.float32)
    obs[1, 2:] = np.nan  # trajectory 1 has length 2: padding is never checked
    act = np.zeros((2, 4, 2), np.float32)
    act[1, 3] = 5.0
    d = D.load_demos(_save(tmp_path, observations=obs, actions=act), obs_size=3, action_size=2)
    np.testing.assert_array_equal(d.lengths, [4, 2])
    assert d.meta == {"env": "test"}


def _expect(path, pattern, **kw):
    with pytest.raises(DemoError, match=re.escape(str(path)) + r".*" + pattern):
        D.load_demos(path, **kw)


BAD_CASES = {
    "missing": (dict(rewards=None), r"missing field.*rewards"),
    "rank_obs": (dict(observations=np.zeros((2, 4), np.float32)), r"field 'observations'.*rank 3"),
    "rank_rewards": (dict(rewards=np.ones((2, 4, 1), np.float32)), r"field 'rewards'.*rank 2"),
    "rank_lengths": (dict(lengths=np.array([[4, 2]], np.int32)), r"field 'lengths'.*rank 1"),
    "actions_leading": (dict(actions=np.zeros((2, 3, 2), np.float32)), r"field 'actions'.*leading shape"),
    "rewards_shape": (dict(rewards=np.ones((2, 5), np.float32)), r"field 'rewards'.*shape"),
    "lengths_shape": (dict(lengths=np.array([4, 2, 1], np.int32)), r"field 'lengths'.*shape"),
    "nan_obs": (dict(observations=np.full((2, 4, 3), np.nan, np.float32)), r"field 'observations'.*finite"),
    "inf_rewards": (dict(rewards=np.array([[1, np.inf, 1, 1], [1, 1, 0, 0]], np.float32)), r"field 'rewards'.*finite"),
    "nan_actions": (dict(actions=np.full((2, 4, 2), np.nan, np.float32)), r"field 'actions'.*finite"),
    "actions_range": (dict(actions=np.full((2, 4, 2), 1.5, np.float32)), r"field 'actions'.*\[-1, 1\]"),
    "actions_range_neg": (dict(actions=np.full((2, 4, 2), -1.01, np.float32)), r"field 'actions'.*\[-1, 1\]"),
    "length_0": (dict(lengths=np.array([4, 0], np.int32)), r"field 'lengths'.*lengths\[1\] = 0"),
    "length_gt_T": (dict(lengths=np.array([5, 2], np.int32)), r"field 'lengths'.*lengths\[0\] = 5"),
    "length_float": (dict(lengths=np.array([4.0, 2.0])), r"field 'lengths'.*integers"),
    "empty": (
        dict(
            observations=np.zeros((0, 4, 3), np.float32),
            actions=np.zeros((0, 4, 2), np.float32),
            rewards=np.zeros((0, 4), np.float32),
            lengths=np.zeros((0,), np.int32),
            noisy=np.zeros((0,), bool),
        ),
        r"field 'observations'.*at least one trajectory",
    ),
    "noisy_len": (dict(noisy=np.array([False, True, True])), r"field 'noisy'"),
    "obs_int": (dict(observations=np.zeros((2, 4, 3), np.int32)), r"field 'observations'.*floating"),
    "meta_json": (dict(meta=np.asarray("{not json")), r"field 'meta'.*JSON"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_load_demos_validation_errors(tmp_path, case):
    changes, pattern = BAD_CASES[case]
    path = _save(tmp_path, **changes)
    _expect(path, pattern)


def test_load_demos_obs_size_mismatch(tmp_path):
    path = _save(tmp_path)
    _expect(path, r"field 'observations'.*obs size 5", obs_size=5, action_size=2)


def test_load_demos_action_size_mismatch(tmp_path):
    path = _save(tmp_path)
    _expect(path, r"field 'actions'.*action size 3", obs_size=3, action_size=3)


def test_load_demos_longer_than_episode(tmp_path):
    path = _save(tmp_path)
    _expect(path, r"field 'lengths'.*<= 3 \(the episode length\)", max_length=3)


@pytest.mark.parametrize("content", [b"this is not a zip file\n", b"PK\x03\x04truncated"])
def test_load_demos_unreadable_file(tmp_path, content):
    path = tmp_path / "garbage.npz"
    path.write_bytes(content)
    _expect(path, r"cannot read")


def test_load_demos_pickled_object_rejected(tmp_path):
    path = tmp_path / "obj.npz"
    arrays = _valid_arrays()
    arrays["meta"] = np.array([{"a": 1}], dtype=object)
    np.savez(path, **arrays)
    _expect(path, r"cannot read")


def test_load_demos_no_shipped_set(tmp_path, monkeypatch):
    monkeypatch.setattr(D, "DATA_DIR", tmp_path / "no_data")
    monkeypatch.chdir(tmp_path)  # no file named 'walker2d' in the cwd
    with pytest.raises(DemoError, match=r"no shipped demonstration set for env 'walker2d'.*demos=PATH"):
        D.load_demos("walker2d")
    with pytest.raises(DemoError, match=r"^no shipped demonstration set for env 'cartpole' \(looked for .*\); pass demos=PATH"):
        D.load_demos("cartpole")  # the test env ships none


def test_load_demos_missing_path(tmp_path):
    with pytest.raises(DemoError, match=r"nope\.npz.*neither a file nor an env name.*walker2d"):
        D.load_demos(tmp_path / "nope.npz")


def test_demo_error_is_config_error():
    assert issubclass(DemoError, ConfigError)


def test_check_names_source():
    d = D.Demonstrations.from_arrays(np.zeros((1, 2, 3)), np.zeros((1, 2, 1)), np.zeros((1, 2)))
    with pytest.raises(DemoError, match=r"^mysource: field 'observations'.*obs size 4"):
        D.check(d, "mysource", obs_size=4)


def test_returns_ignores_nonfinite_padding():
    r = np.array([[1.0, 2.0, np.nan], [3.0, np.inf, 1.0]], np.float32)
    d = D.Demonstrations.from_arrays(np.zeros((2, 3, 1)), np.zeros((2, 3, 1)), r, lengths=[2, 1])
    # valid steps only: [1 + 2, 3]
    np.testing.assert_array_equal(d.returns(), [3.0, 3.0])


# ----------------------------------------------------------------------------------------------
# 10. config
# ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def lfnd_cfg():
    return C.compose_config(
        ["env=hopper", "method=lfnd", "method.weighting=linear", "method.delta=20", "method.lam=0.5", "seed=3", "num_timesteps=2e6"]
    )


def test_compose_config_overrides(lfnd_cfg):
    cfg = C.to_train_config(lfnd_cfg)
    assert isinstance(cfg, C.TrainConfig)
    assert cfg.env.name == "hopper"
    assert cfg.env.discounting == 0.997  # from conf/env/hopper.yaml
    assert cfg.method.name == "lfnd"
    assert cfg.method.weighting == "linear"
    assert cfg.method.delta == 20.0
    assert cfg.method.lam == 0.5
    assert cfg.method.demo_batch_size == 1024
    assert cfg.seed == 3
    assert cfg.num_timesteps == 2e6
    assert cfg.algo.name == "ppo" and cfg.algo.clip_eps == 0.2
    assert cfg.size.name == "auto" and cfg.size.num_envs is None
    C.validate(cfg)


def test_compose_config_defaults():
    cfg = C.to_train_config(C.compose_config([]))
    assert (cfg.env.name, cfg.method.name, cfg.size.name, cfg.seed, cfg.num_timesteps) == ("walker2d", "lfnd", "auto", 0, None)


def _tiny(extra=()):
    return C.to_train_config(C.compose_config(["size=tiny", *extra]))


def test_schedule_tiny_walker2d():
    s = C.schedule(_tiny(["env=walker2d"]))
    # sequences = batch 16 * minibatches 4 = 64; unrolls = 64 / 16 envs = 4
    # steps/iter = 64 * unroll 20 * action_repeat 1 = 1280; budget 2e4 -> ceil(15.625) = 16 iters
    # num_evals = min(4, 16) = 4; iters_per_eval = ceil(16 / 4) = 4; total 16
    assert s == C.Schedule(
        num_envs=16,
        batch_size=16,
        num_minibatches=4,
        unroll_length=20,
        num_unrolls=4,
        env_steps_per_iter=1280,
        iters_per_eval=4,
        num_evals=4,
        num_iterations=16,
        episode_length=1000,
        num_eval_envs=8,
        policy_hidden_sizes=(32, 32),
        value_hidden_sizes=(32, 32),
    )


def test_schedule_tiny_inverted_pendulum_rounds_up():
    s = C.schedule(_tiny(["env=inverted_pendulum"]))
    # unroll 5 -> steps/iter = 64 * 5 = 320; 2e4 / 320 = 62.5 -> 63 iters;
    # iters_per_eval = ceil(63 / 4) = 16; num_iterations = 16 * 4 = 64 >= 63
    assert (s.unroll_length, s.env_steps_per_iter, s.iters_per_eval, s.num_evals, s.num_iterations) == (5, 320, 16, 4, 64)


@pytest.mark.parametrize(
    "timesteps, expected",
    [
        # 1e4 / 1280 = 7.8 -> 8 iters; 4 evals of 2
        ("1e4", (2, 4, 8)),
        # 3000 / 1280 = 2.3 -> 3 iters; num_evals capped at 3, 1 iter each
        ("3000", (1, 3, 3)),
        # 6000 / 1280 = 4.7 -> 5 iters; ceil(5/4) = 2 per eval -> 8 iters
        ("6000", (2, 4, 8)),
        # 1 step -> at least 1 iteration
        ("1", (1, 1, 1)),
    ],
)
def test_schedule_budget(timesteps, expected):
    s = C.schedule(_tiny(["env=walker2d", f"num_timesteps={timesteps}"]))
    assert (s.iters_per_eval, s.num_evals, s.num_iterations) == expected


def test_schedule_needs_resolved_size():
    with pytest.raises(ConfigError, match=r"size=auto must be resolved"):
        C.schedule(C.TrainConfig())


def test_schedule_num_envs_must_divide_sequences():
    cfg = _tiny(["size.num_envs=24"])
    # 16 * 4 = 64 sequences, 64 % 24 != 0
    with pytest.raises(ConfigError, match=r"size\.num_envs \(24\) must divide .*\(64\)"):
        C.schedule(cfg)


def test_resolve_size_cpu_and_gpu():
    cfg = C.to_train_config(C.compose_config([]))
    cpu, why = C.resolve_size(cfg, backend="cpu")
    assert "cpu" in why
    s = cpu.size
    assert (s.name, s.num_envs, s.batch_size, s.num_minibatches, s.num_evals, s.num_eval_envs) == ("cpu", 32, 32, 8, 10, 16)
    assert s.num_timesteps == 2e5 and s.policy_hidden_sizes == [32, 32] and s.value_hidden_sizes == [64, 64]
    gpu, why = C.resolve_size(cfg, backend="gpu")
    assert "gpu" in why
    s = gpu.size
    assert (s.name, s.num_envs, s.batch_size, s.num_minibatches, s.num_evals, s.num_eval_envs) == ("gpu", 2048, 1024, 32, 20, 128)
    assert s.num_timesteps is None and s.value_hidden_sizes == [256] * 5
    # the input is not mutated
    assert cfg.size.name == "auto" and cfg.size.num_envs is None
    # a resolved cpu config schedules: 32*8 = 256 sequences / 32 envs = 8 unrolls; 256*20 = 5120
    # steps/iter; 2e5 / 5120 = 39.06 -> 40 iters; ceil(40/10) = 4 per eval
    sc = C.schedule(cpu)
    assert (sc.num_unrolls, sc.env_steps_per_iter, sc.iters_per_eval, sc.num_iterations) == (8, 5120, 4, 40)
    # gpu: 1024*32 = 32768 sequences / 2048 envs = 16 unrolls; 32768*20 = 655360 steps/iter;
    # budget = walker2d's 5e7 (preset None): 76.3 -> 77 iters; ceil(77/20) = 4 per eval -> 80
    sg = C.schedule(gpu)
    assert (sg.num_unrolls, sg.env_steps_per_iter, sg.iters_per_eval, sg.num_evals, sg.num_iterations) == (16, 655360, 4, 20, 80)
    assert sg.policy_hidden_sizes == (32,) * 4 and sg.value_hidden_sizes == (256,) * 5


def test_resolve_size_tpu_counts_as_gpu_preset():
    cfg = C.to_train_config(C.compose_config([]))
    assert C.resolve_size(cfg, backend="tpu")[0].size.name == "gpu"


def test_resolve_size_keeps_explicit_overrides():
    cfg = C.to_train_config(C.compose_config(["size.num_envs=8", "size.num_evals=3"]))
    for backend, batch in (("cpu", 32), ("gpu", 1024)):
        s = C.resolve_size(cfg, backend=backend)[0].size
        assert s.num_envs == 8 and s.num_evals == 3 and s.batch_size == batch


def test_resolve_size_leaves_named_preset():
    cfg = _tiny()
    out, why = C.resolve_size(cfg, backend="gpu")
    assert out.size == cfg.size and out.size.name == "tiny" and why == "size=tiny"


def _with(cfg, **parts):
    """dataclasses.replace on nested sections: _with(cfg, env=dict(name='x'))."""
    return dataclasses.replace(cfg, **{k: dataclasses.replace(getattr(cfg, k), **v) for k, v in parts.items()})


def test_validate_accepts_defaults():
    C.validate(C.TrainConfig())
    C.validate(_with(C.TrainConfig(), method=dict(name="lfnd", lam=0.0)))  # lam = 0 is allowed


@pytest.mark.parametrize(
    "parts, pattern",
    [
        (dict(env=dict(name="pong")), r"unknown env 'pong'; valid: cartpole, halfcheetah, hopper, humanoid, humanoidstandup, inverted_pendulum, walker2d"),
        (dict(method=dict(name="gail")), r"unknown method 'gail'; valid: rl, lfnd, lfnd_now"),
        (dict(method=dict(weighting="sqrt")), r"unknown method\.weighting 'sqrt'; valid: one_zero, linear, log, uniform"),
        (dict(env=dict(backend="bullet")), r"unknown env\.backend 'bullet'; valid: mjx, generalized, positional, spring, jax"),
        (dict(env=dict(backend="jax")), r"env\.backend 'jax' is only for cartpole; env 'walker2d' runs on mjx, generalized, positional, spring"),
        (dict(env=dict(name="cartpole")), r"env\.backend 'mjx' is a brax backend; env 'cartpole' is pure JAX: use env\.backend=jax"),
        (dict(size=dict(name="huge")), r"unknown size 'huge'"),
        (dict(method=dict(name="lfnd", delta=0.0)), r"method\.delta must be > 0"),
        (dict(method=dict(name="lfnd", delta=-1.0)), r"method\.delta must be > 0"),
        (dict(method=dict(name="lfnd", lam=-0.1)), r"method\.lam must be >= 0"),
        (dict(method=dict(name="lfnd", demo_batch_size=0)), r"method\.demo_batch_size"),
        (dict(env=dict(discounting=0.0)), r"env\.discounting"),
        (dict(algo=dict(gae_lambda=1.5)), r"algo\.gae_lambda"),
        (dict(algo=dict(clip_eps=0.0)), r"algo\.clip_eps"),
        (dict(algo=dict(policy_scale="tanh")), r"unknown algo\.policy_scale 'tanh'; valid: learned, state"),
    ],
)
def test_validate_rejects(parts, pattern):
    with pytest.raises(ConfigError, match=pattern):
        C.validate(_with(C.TrainConfig(), **parts))


def test_validate_rejects_nonpositive_timesteps():
    with pytest.raises(ConfigError, match=r"num_timesteps must be > 0"):
        C.validate(dataclasses.replace(C.TrainConfig(), num_timesteps=-1.0))


def test_composed_bad_weighting_fails_validation():
    cfg = C.to_train_config(C.compose_config(["method=lfnd", "method.weighting=sqrt"]))
    with pytest.raises(ConfigError, match=r"method\.weighting 'sqrt'; valid: one_zero"):
        C.validate(cfg)


# ----------------------------------------------------------------------------------------------
# The cartpole test env: classic cart-pole equations, brax inverted_pendulum's interface
# ----------------------------------------------------------------------------------------------


def test_cartpole_substep_hand_computed():
    from lfnd_jax.cartpole import substep

    # Pole at 0.1 rad, at rest, no force: M = 15.5 kg, temp = 0,
    # thdd = 9.81 sin(0.1) / (0.3 (4/3 - 5 cos(0.1)^2 / 15.5)), xdd = -5 * 0.3 * thdd cos(0.1) / 15.5.
    thdd = 9.81 * math.sin(0.1) / (0.3 * (4 / 3 - 5 * math.cos(0.1) ** 2 / 15.5))
    xdd = -5 * 0.3 * thdd * math.cos(0.1) / 15.5
    expected = [0.02 * 0.02 * xdd, 0.1 + 0.02 * 0.02 * thdd, 0.02 * xdd, 0.02 * thdd]
    np.testing.assert_allclose(substep(jnp.array([0.0, 0.1, 0.0, 0.0]), jnp.array(0.0)), expected, **F32)
    # Upright at rest is an equilibrium; a push to +x tips the pole back (angle < 0), as brax's
    # hinge does; the slider stops the cart at +-1 m.
    np.testing.assert_array_equal(substep(jnp.zeros(4), jnp.array(0.0)), np.zeros(4))
    pushed = substep(jnp.zeros(4), jnp.array(300.0))
    assert pushed[0] > 0 and pushed[2] > 0 and pushed[1] < 0 and pushed[3] < 0
    stopped = substep(jnp.array([0.999, 0.0, 1.0, 0.0]), jnp.array(0.0))
    assert stopped[0] == 1.0 and stopped[2] == 0.0


def test_cartpole_has_brax_inverted_pendulums_interface():
    from lfnd_jax.envs import make_env

    env = make_env("cartpole")
    assert (env.observation_size, env.action_size, env.backend) == (4, 1, "jax")
    state = env.reset(jax.random.PRNGKey(0))
    assert state.obs.shape == (4,) and (np.abs(state.obs) <= 0.01).all() and state.pipeline_state is None
    assert (float(state.reward), float(state.done), state.metrics, set(state.info)) == (0.0, 0.0, {}, {"time_out"})
    step = env.step(state, jnp.array([2.0]))  # clipped to 1: 300 N
    np.testing.assert_allclose(step.obs, env.step(state, jnp.array([1.0])).obs)
    assert (float(step.reward), float(step.done)) == (1.0, 0.0)
    tipped = env.step(state.replace(obs=jnp.array([0.0, 0.25, 0.0, 0.0])), jnp.zeros(1))
    assert float(tipped.done) == float(tipped.info["time_out"]) == 1.0  # |angle| > 0.2
    with pytest.raises(ConfigError, match=r"env\.backend 'generalized' is a brax backend; env 'cartpole' is pure JAX"):
        make_env("cartpole", "generalized")
    assert C.to_train_config(C.compose_config(["env=cartpole"])).env.backend == "jax"


def test_git_revision_is_fixed_at_the_first_call(monkeypatch):
    from lfnd_jax.provenance import git_revision

    git_revision.cache_clear()
    try:
        monkeypatch.setenv("LFND_GIT_REVISION", "abc1234")
        assert git_revision() == "abc1234"
        monkeypatch.setenv("LFND_GIT_REVISION", "def5678")  # as a commit landing mid-run would
        assert git_revision() == "abc1234"
    finally:
        git_revision.cache_clear()


def test_a_sets_digest_is_its_content_not_its_meta_or_file(tmp_path):
    """`digest` is the sha256 of the arrays as float32 / int32 / bool bytes, in that order, so it
    is the same for a saved-and-loaded copy and for other `meta`, and changes with one reward;
    `describe` adds the file's size and the flags to the set's meta."""
    obs, act, rew = np.arange(12.0).reshape(2, 3, 2), np.zeros((2, 3, 1)), np.ones((2, 3))
    demos = D.Demonstrations.from_arrays(obs, act, rew, lengths=[3, 2], noisy=[False, True], meta=dict(env="x"))
    by_hand = hashlib.sha256(
        obs.astype(np.float32).tobytes() + act.astype(np.float32).tobytes() + rew.astype(np.float32).tobytes()
        + np.array([3, 2], np.int32).tobytes() + np.array([False, True]).tobytes()
    ).hexdigest()
    assert D.digest(demos) == by_hand
    path = D.save_demos(demos, tmp_path / "set.npz")
    assert D.digest(D.load_demos(path)) == by_hand
    assert D.digest(dataclasses.replace(demos, meta=dict(env="y"))) == by_hand
    changed = demos.rewards.copy()
    changed[0, 1] = 2.0
    assert D.digest(dataclasses.replace(demos, rewards=changed)) != by_hand
    record = D.describe(demos, path)
    assert record == dict(demos.meta, file="set.npz", bytes=path.stat().st_size, digest=by_hand, noisy=[False, True])
    assert record["env"] == "x"
