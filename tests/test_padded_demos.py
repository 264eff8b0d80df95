"""Demo sets as run-time arguments: the padded instances' masked pieces against hand-computed
values, padding that changes nothing (garbage in the padded slots included), and two sets of one
shape trained by one compiled program with the results of separate `make_train_fn` runs."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from conftest import count_compiles, trpo_hyper
from overrides import PENDULUM

from lfnd_jax import Demonstrations, compose_config, losses, make_train_fn, make_trainer
from lfnd_jax import demos as D
from lfnd_jax import distributions as dist
from lfnd_jax import normalize as norm
from lfnd_jax.algos import bc, ppo, trpo
from lfnd_jax.weighting import auroc, trajectory_means

F32 = dict(rtol=1e-5, atol=1e-6)
GARBAGE = 7.5  # what the padded slots hold in the tests below (finite: a padded set holds zeros)


def _pad(x, slots, value=GARBAGE):
    """`x` [M, ...] followed by `slots - M` rows of `value`."""
    x = jnp.asarray(x)
    return jnp.concatenate([x, jnp.full((slots - x.shape[0],) + x.shape[1:], value, x.dtype)])


def _valid(m, slots):
    return jnp.arange(slots) < m


# ----------------------------------------------------------------------------------------------
# Masked reductions, by hand
# ----------------------------------------------------------------------------------------------


def test_masked_mean_and_losses_by_hand():
    x = jnp.asarray([1.0, 2.0, 6.0, 100.0, -3.0])
    valid = jnp.asarray([True, True, True, False, False])
    np.testing.assert_allclose(losses.masked_mean(x, valid), 3.0, **F32)  # (1 + 2 + 6) / 3
    np.testing.assert_allclose(losses.masked_mean(x), 106 / 5, **F32)
    # -w * logp over the valid three: [1, 1, 0] -> 2 / 3; the padded slots' w and logp are garbage
    logp, w = jnp.asarray([-1.0, -2.0, -0.5, 50.0, 9.0]), jnp.asarray([1.0, 0.5, 0.0, 3.0, 3.0])
    np.testing.assert_allclose(losses.bc_loss(logp, w, valid), 2 / 3, **F32)
    np.testing.assert_allclose(losses.imitation_loss(logp, valid), 3.5 / 3, **F32)  # -(-1 - 2 - 0.5) / 3


def test_masked_mean_gives_padded_entries_no_gradient():
    valid = _valid(3, 5)
    g = jax.grad(lambda x: losses.masked_mean(x**2, valid))(jnp.asarray([1.0, 2.0, 3.0, GARBAGE, GARBAGE]))
    np.testing.assert_allclose(g, [2 / 3, 4 / 3, 2.0, 0.0, 0.0], **F32)  # d/dx_i (x_i^2 / 3) = 2 x_i / 3


def test_trajectory_means_and_auroc_ignore_padding():
    # traj 0: (1 + 2) / 2 = 1.5; traj 1: 3; traj 2: (4 + 5) / 2 = 4.5; the padded slots (index 0) count nothing
    w = _pad([1.0, 2.0, 3.0, 4.0, 5.0], 8)
    idx = jnp.asarray([0, 0, 1, 2, 2, 0, 0, 0])
    np.testing.assert_allclose(trajectory_means(w, idx, 3, _valid(5, 8)), [1.5, 3.0, 4.5], **F32)
    # labels traced too: clean 0 and 2 above noisy 1 -> 1; flipped -> 0; no noisy class -> NaN
    f = jax.jit(auroc)
    assert float(f(jnp.asarray([1.5, 3.0, 4.5]), jnp.asarray([True, False, True]))) == 0.5  # 4.5 > 3, 1.5 < 3
    assert float(f(jnp.asarray([4.0, 3.0, 4.5]), jnp.asarray([True, False, True]))) == 1.0
    assert float(f(jnp.asarray([4.0, 3.0, 4.5]), jnp.asarray([False, True, False]))) == 0.0
    assert np.isnan(float(f(jnp.asarray([4.0, 3.0, 4.5]), jnp.ones(3, bool))))


def test_masked_statistics_update_counts_valid_rows_only():
    rng = np.random.default_rng(0)
    first, rows = rng.normal(2.0, 3.0, (6, 3)).astype(np.float32), rng.normal(-1.0, 0.5, (5, 3)).astype(np.float32)
    start = norm.update(norm.init(3), jnp.asarray(first))
    masked = norm.update(start, _pad(rows, 9), _valid(5, 9))
    compact = norm.update(start, jnp.asarray(rows))
    allx = np.concatenate([first, rows])
    assert float(masked.count) == 11
    np.testing.assert_allclose(masked.mean, allx.mean(0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(masked.m2 / masked.count, allx.var(0), rtol=1e-4)
    for a, b in zip(jax.tree.leaves(masked), jax.tree.leaves(compact)):
        np.testing.assert_allclose(a, b, **F32)


# ----------------------------------------------------------------------------------------------
# Sampling draws valid instances only
# ----------------------------------------------------------------------------------------------


def test_sample_draws_uniformly_among_valid_instances_only():
    key = jax.random.PRNGKey(3)
    idx = np.asarray(jax.jit(D.sample, static_argnums=1)(key, (20000,), _valid(5, 12)))
    assert idx.min() == 0 and idx.max() == 4
    np.testing.assert_allclose(np.bincount(idx) / idx.size, np.full(5, 0.2), atol=0.01)
    # the traced bound draws exactly what randint draws for the same static bound
    np.testing.assert_array_equal(idx, jax.random.randint(key, (20000,), 0, 5))


def test_stack_needs_one_shape():
    d = Demonstrations.from_arrays(np.zeros((2, 4, 3)), np.zeros((2, 4, 1)), np.ones((2, 4)), lengths=[4, 2])
    e = Demonstrations.from_arrays(np.zeros((2, 5, 3)), np.zeros((2, 5, 1)), np.ones((2, 5)), lengths=[1, 2])
    stacked = D.stack([D.instances(d, 0.9), D.instances(dataclasses.replace(d, lengths=np.array([1, 1], np.int32)), 0.9)])
    assert stacked.q.shape == (2, 8) and stacked.num_trajectories == 2
    np.testing.assert_array_equal(stacked.valid.sum(axis=1), [6, 2])
    with pytest.raises(D.DemoError, match=r"different shapes cannot share one program: \(N, N\*T\) = \(2, 8\), \(2, 10\)"):
        D.stack([D.instances(d, 0.9), D.instances(e, 0.9)])


# ----------------------------------------------------------------------------------------------
# Garbage in the padded slots changes no update
# ----------------------------------------------------------------------------------------------

M, SLOTS = 32, 48  # the synthetic problem's demo instances, padded


@pytest.fixture(scope="module")
def problem(synthetic):
    """The synthetic policy-update problem (conftest), its 32 demo instances compact and padded
    to 48 slots of garbage (observations, actions in [-1, 1], weights)."""
    nets, params, stats, batch, compact, _, _ = synthetic
    padded = ppo.DemoBatch(
        _pad(compact.obs, SLOTS), _pad(compact.actions, SLOTS, 0.9), _pad(compact.weights, SLOTS), _valid(M, SLOTS)
    )
    return nets, params, stats, batch, compact, padded


def _assert_trees_close(a, b, **tol):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_allclose(x, y, **(tol or F32))


def test_padded_demo_loss_and_gradient_equal_compact(problem):
    nets, params, stats, _, compact, padded = problem

    def demo_loss(p, demos):
        loc, scale = nets.dist(p, stats, demos.obs)
        return losses.bc_loss(dist.log_prob(demos.actions, loc, scale), demos.weights, demos.valid)

    (lc, gc), (lp, gp) = (jax.value_and_grad(demo_loss)(params, d) for d in (compact, padded))
    np.testing.assert_allclose(lp, lc, **F32)
    _assert_trees_close(gp, gc)
    nll = lambda d: bc.demo_nll(params, nets, stats, d.obs, d.actions, d.valid)
    np.testing.assert_allclose(nll(padded), nll(compact), **F32)


def test_padded_demos_change_no_trpo_step(problem):
    """Eq. 1's objective over all demo instances and the KL on the demo states (kl_on_demos): the
    padded slots' contents change nothing, bitwise. Against the compact set the sums run over 48
    slots instead of 32 and round differently (the objective's gradient by ~1e-6); 10 float32 CG
    iterations on this ill-conditioned Fisher amplify any such change (measured: scaling the
    gradient by 1 + 1e-7 moves the CG direction by 2e-2 of 1.9), so that step agrees loosely,
    relative to its size."""
    nets, params, stats, batch, compact, padded = problem
    zeros = ppo.DemoBatch(*(_pad(x[:M], SLOTS, 0.0) for x in (padded.obs, padded.actions, padded.weights)), padded.valid)
    hp, optimizer, update = trpo_hyper(), optax.adam(1e-3), jax.jit(trpo.update, static_argnums=(2, 3))
    run = lambda demos: update(params, optimizer.init(params.value), optimizer, nets, stats, hp, batch, demos, jax.random.PRNGKey(2))
    (pc, _, mc), (pp, _, mp), (pz, _, mz) = run(compact), run(padded), run(zeros)
    for a, b in zip(jax.tree.leaves((pp, mp)), jax.tree.leaves((pz, mz))):
        np.testing.assert_array_equal(a, b)
    for m in (mc, mp):
        assert m["line_search_accepted"] == 1 and 0 < m["kl"] <= hp.max_kl and m["surrogate_improvement"] > 0
    flat = lambda p: np.concatenate([np.ravel(x) for x in jax.tree.leaves(p)])
    step, gap = flat(pp) - flat(params), flat(pp) - flat(pc)
    # Measured: |gap| / |step| = 0.097 on the CI-sized CPU (max |gap| 3.2e-3, one machine; an
    # absolute 2e-3 bound that held on another failed there); the directions agree, the rounding not.
    assert np.linalg.norm(gap) < 0.25 * np.linalg.norm(step), (np.linalg.norm(gap), np.linalg.norm(step))


def test_padded_demos_change_no_ppo_update(problem):
    """Minibatches drawn among the valid instances: the same draws, so the same update, bitwise."""
    nets, params, stats, batch, compact, padded = problem
    hp = ppo.PPOHyper(clip_eps=0.2, value_cost=0.5, entropy_cost=0.01, lam=1.0, normalize_advantage=True, num_epochs=2,
                      num_minibatches=4, demo_batch_size=16)
    optimizer = optax.adam(1e-3)
    update = jax.jit(ppo.update, static_argnums=(2, 3))
    run = lambda demos: update(params, optimizer.init(params), optimizer, nets, stats, hp, batch, demos, jax.random.PRNGKey(2))
    (pc, _, mc), (pp, _, mp) = run(compact), run(padded)
    for a, b in zip(jax.tree.leaves(pp), jax.tree.leaves(pc)):
        np.testing.assert_array_equal(a, b)
    _assert_trees_close(mp, mc)


# ----------------------------------------------------------------------------------------------
# One compiled program for every set of one shape
# ----------------------------------------------------------------------------------------------

SHORT = PENDULUM + ["method=lfnd", "num_timesteps=640", "size.num_evals=1"]  # 2 iterations of 320 steps


def test_two_sets_of_one_shape_share_one_compiled_program(pendulum_env, noisy_demos):
    """`jit(Trainer.train)` compiles once for two sets of 8 x 1000 slots with different valid
    instances (one without noisy flags), and gives each set what its own `make_train_fn` gives."""
    other = Demonstrations.from_arrays(
        noisy_demos.observations[::-1], noisy_demos.actions[::-1], noisy_demos.rewards[::-1],
        lengths=np.minimum(noisy_demos.lengths[::-1], 600),
    )
    assert int(other.lengths.sum()) != int(noisy_demos.lengths.sum()) and other.noisy is None
    cfg = compose_config(SHORT)
    trainer = make_trainer(cfg, pendulum_env)
    sets = [trainer.instances(noisy_demos), trainer.instances(other)]
    key = jax.random.key(0)
    train = jax.jit(trainer.train)
    first, compiles = count_compiles(lambda: train(key, sets[0]))
    assert compiles == 1
    second, compiles = count_compiles(lambda: train(key, sets[1]))
    assert compiles == 0, "a second set of the same shape must reuse the compiled program"
    for demos, (state, metrics) in zip((noisy_demos, other), (first, second)):
        ref_state, ref_metrics = jax.jit(make_train_fn(cfg, pendulum_env, demos))(key)
        _assert_trees_close(state.params, ref_state.params)
        _assert_trees_close(metrics, ref_metrics)
        m = int(demos.lengths.sum())
        assert np.all(np.asarray(state.demo_weight_sum)[m:] == 0)  # padded slots never get weight
        np.testing.assert_allclose(np.asarray(state.demo_weight_sum)[:m], np.asarray(ref_state.demo_weight_sum)[:m], **F32)
    assert np.isfinite(first[1]["iteration"]["demo_auroc"]).all()
    assert np.isnan(second[1]["iteration"]["demo_auroc"]).all()  # no noisy flags: no AUROC
