"""Shared, session-scoped fixtures: a fast CPU env, demo sets made by rolling out policies, and a
synthetic policy-update problem.

JAX's persistent compilation cache is on (JAX_COMPILATION_CACHE_DIR, default ~/.cache/lfnd_jax)
so that CLI subprocesses and reruns reuse compiled programs.
"""

import os

os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.expanduser("~/.cache/lfnd_jax/jax"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import optax  # noqa: E402
import pytest  # noqa: E402

from lfnd_jax import Demonstrations, make_env  # noqa: E402
from lfnd_jax import normalize as norm  # noqa: E402
from lfnd_jax.algos import ppo, trpo  # noqa: E402
from lfnd_jax.algos.ppo import Batch, DemoBatch  # noqa: E402
from lfnd_jax.demos import collect  # noqa: E402
from lfnd_jax.networks import make_networks  # noqa: E402

# A smooth linear controller, tanh(K . [angle, angular vel, cart pos, cart vel] + noise), that
# balances the cartpole for the full 1000 steps (K found by a grid search, 16 of 16 noisy
# episodes; brax's inverted pendulum, damped, was balanced by [5, 0.5, 0.3, 0.3], which holds
# the undamped cartpole only 160-400 steps). The exploration noise makes the demos visit more
# than the upright equilibrium, as a trained stochastic expert's would.
EXPERT_GAINS = jnp.array([10.0, 1.0, 0.3, 0.3])
EXPERT_NOISE = 0.5


def expert_policy(obs: jax.Array, key: jax.Array) -> jax.Array:
    k = EXPERT_GAINS
    u = k[0] * obs[1] + k[1] * obs[3] + k[2] * obs[0] + k[3] * obs[2]
    return jnp.tanh(u + EXPERT_NOISE * jax.random.normal(key))[None]


def poor_policy(obs: jax.Array, key: jax.Array = None) -> jax.Array:
    """Pushes the cart back and forth regardless of the pole: falls within ~10 steps."""
    return 0.3 * jnp.sin(50.0 * obs[0])[None]


def concat(a: Demonstrations, b: Demonstrations, noisy_b: bool = True) -> Demonstrations:
    cat = lambda x, y: np.concatenate([x, y])
    return Demonstrations.from_arrays(
        cat(a.observations, b.observations),
        cat(a.actions, b.actions),
        cat(a.rewards, b.rewards),
        lengths=cat(a.lengths, b.lengths),
        noisy=[False] * a.num_trajectories + [noisy_b] * b.num_trajectories,
    )


@pytest.fixture(scope="session")
def pendulum_env():
    return make_env("cartpole")


@pytest.fixture(scope="session")
def clean_demos(pendulum_env):
    return collect(pendulum_env, expert_policy, jax.random.PRNGKey(1), 4, 1000)


@pytest.fixture(scope="session")
def noisy_demos(pendulum_env, clean_demos):
    """4 expert + 4 poor trajectories, with ground-truth `noisy` flags (a 50%-noisy set)."""
    poor = collect(pendulum_env, poor_policy, jax.random.PRNGKey(2), 4, 1000)
    return concat(clean_demos, poor)


def count_compiles(fn):
    """`fn()` with the persistent cache off; returns (its result, the backend compiles it caused)."""
    compiles = []
    listener = lambda event, duration, **kw: compiles.append(event) if event == "/jax/core/compile/backend_compile_duration" else None
    jax.monitoring.register_event_duration_secs_listener(listener)
    cache = jax.config.jax_enable_compilation_cache
    jax.config.update("jax_enable_compilation_cache", False)
    try:
        out = jax.block_until_ready(fn())
    finally:
        jax.config.update("jax_enable_compilation_cache", cache)
        jax.monitoring.unregister_event_duration_listener(listener)
    return out, len(compiles)


def compiles_of_two_iterations(trainer, state) -> tuple[int, int]:
    """Backend compiles (persistent cache off) during the first, and both, calls of the jitted
    `trainer.iteration` on the trainer's demo set: (1, 1) means one XLA program per iteration,
    compiled once."""
    iteration = jax.jit(trainer.iteration)
    state, first = count_compiles(lambda: iteration(state, trainer.demos)[0])
    _, second = count_compiles(lambda: iteration(state, trainer.demos))
    return first, first + second


OBS, ACT = 3, 2  # the synthetic problem's sizes


def ppo_hyper(**kw) -> ppo.PPOHyper:
    """PPO hyperparameters for the synthetic problem (one epoch, one minibatch): the base, then `kw`."""
    base = dict(
        clip_eps=0.2,
        value_cost=0.5,
        entropy_cost=0.01,
        lam=1.0,
        normalize_advantage=True,
        num_epochs=1,
        num_minibatches=1,
        demo_batch_size=32,
    )
    return ppo.PPOHyper(**{**base, **kw})


def trpo_hyper(**kw) -> trpo.TRPOHyper:
    """TRPO hyperparameters for the synthetic problem: the defaults, then `kw`."""
    base = dict(
        max_kl=0.01,
        cg_damping=0.1,
        entropy_cost=0.01,
        lam=1.0,
        backtrack_coef=0.5,
        normalize_advantage=True,
        kl_on_demos=True,
        cg_iters=10,
        max_backtracks=10,
        num_epochs=2,
        num_minibatches=2,
    )
    return trpo.TRPOHyper(**{**base, **kw})


@pytest.fixture(scope="session")
def synthetic():
    """A 3 -> 8 -> 8 policy, 64 on-policy samples with advantages that favour larger action 0,
    and 32 demo instances with weights in [0, 2]."""
    nets = make_networks(OBS, ACT, (8, 8), (8,))
    params = nets.init(jax.random.PRNGKey(0))
    k = jax.random.split(jax.random.PRNGKey(1), 6)
    obs = jax.random.normal(k[0], (64, OBS))
    stats = norm.update(norm.init(OBS), obs)
    loc, scale = nets.dist(params, stats, obs)
    u = loc + scale * jax.random.normal(k[1], loc.shape)
    log_prob = jnp.sum(-0.5 * ((u - loc) / scale) ** 2 - jnp.log(scale) - 0.5 * jnp.log(2 * jnp.pi), -1)
    batch = Batch(obs, u, log_prob, u[:, 0] + 0.5 * jax.random.normal(k[2], (64,)), jax.random.normal(k[3], (64,)))
    demo_obs = jax.random.normal(k[4], (32, OBS))
    demos = DemoBatch(demo_obs, jnp.tanh(demo_obs[:, :ACT]), jax.random.uniform(k[5], (32,), maxval=2.0), jnp.ones(32, bool))
    optimizer = optax.adam(1e-3)
    update = jax.jit(trpo.update, static_argnums=(2, 3))
    return nets, params, stats, batch, demos, optimizer, update
