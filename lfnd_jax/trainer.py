"""`make_train_fn`: the whole LfND/PPO/TRPO training run as pure, jittable, vmappable functions.

One training iteration — rollout, observation-statistics update, GAE, demo weights over every
demo instance, the update on the joint loss (`algo=ppo`: all SGD epochs; `algo=trpo`: the
natural-gradient step and the critic's epochs) — is `Trainer.iteration`, a single XLA program
when jitted. `Trainer.chunk` scans `iters_per_eval` iterations and evaluates; `Trainer.train`
scans all chunks, so `jax.jit(jax.vmap(train))(keys)` trains several seeds in one program.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Optional

import jax
import jax.numpy as jnp
import optax
from brax.envs.base import Env, State
from flax import struct

from lfnd_jax import config as config_lib
from lfnd_jax import demos as demos_lib
from lfnd_jax import guard
from lfnd_jax import normalize as norm
from lfnd_jax import rollout as rollout_lib
from lfnd_jax import weighting
from lfnd_jax.algos import ppo, trpo
from lfnd_jax.envs import eval_env, training_env
from lfnd_jax.networks import Networks, Params, make_networks

Metrics = dict


@struct.dataclass
class TrainState:
    """Everything a run carries from one iteration to the next."""

    params: Params
    opt_state: optax.OptState
    normalizer: norm.RunningStats
    env_state: State
    key: jax.Array  # raw uint32 key
    iteration: jax.Array  # int32, iterations done


@dataclass(frozen=True)
class Trainer:
    """The pure pieces of one run. All take and return pytrees; none touches the host."""

    config: config_lib.TrainConfig
    schedule: config_lib.Schedule
    networks: Networks
    init: Callable[[jax.Array], TrainState]
    iteration: Callable[[TrainState], tuple[TrainState, Metrics]]
    iterations: Callable[[TrainState], tuple[TrainState, Metrics]]  # iters_per_eval of them
    evaluate: Callable[[TrainState], tuple[TrainState, Metrics]]  # draws its key from the state
    evaluate_params: Callable[[Params, norm.RunningStats, jax.Array], Metrics]  # vmappable over snapshots
    chunk: Callable[[TrainState], tuple[TrainState, tuple[Metrics, Metrics]]]
    train: Callable[[jax.Array], tuple[TrainState, Metrics]]


def raw_key(key: jax.Array) -> jax.Array:
    """Accept new-style typed keys and legacy uint32 keys alike (Brax resets need the latter)."""
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        return jax.random.key_data(key)
    return key


def _demo_setup(cfg: config_lib.TrainConfig, env: Env, demos, episode_length: int):
    if cfg.method.name not in config_lib.DEMO_METHODS:
        return None
    if demos is None:
        raise config_lib.ConfigError(
            f"method={cfg.method.name} needs demonstrations: pass demos=PATH (or a shipped set's name)"
        )
    if isinstance(demos, demos_lib.Demonstrations):
        demos_lib.check(demos, "demos", env.observation_size, env.action_size, episode_length)
    else:
        demos = demos_lib.load_demos(demos, env.observation_size, env.action_size, episode_length)
    return demos_lib.instances(demos, cfg.env.discounting)


def make_trainer(cfg: Any, env: Env, demos: Optional[Any] = None) -> Trainer:
    """Build the pure training functions for `cfg` (TrainConfig or Hydra config) on `env`.

    `demos`: a `Demonstrations`, a shipped set's name or a `.npz` path; required by `lfnd` and
    `lfnd_now`, ignored by `rl`.
    """
    cfg, _ = config_lib.resolve_size(config_lib.to_train_config(cfg))
    sched = config_lib.schedule(cfg)
    e, a, m = cfg.env, cfg.algo, cfg.method
    inst = _demo_setup(cfg, env, demos, sched.episode_length)
    form = "uniform" if m.name == "lfnd_now" else m.weighting

    networks = make_networks(env.observation_size, env.action_size, sched.policy_hidden_sizes, sched.value_hidden_sizes)
    # TRPO's Adam trains the critic only, at its own step size; PPO's trains both networks.
    optimizer = optax.adam(a.value_learning_rate if a.name == "trpo" else e.learning_rate)
    if a.max_grad_norm:
        optimizer = optax.chain(optax.clip_by_global_norm(a.max_grad_norm), optimizer)
    lam = m.lam if inst is not None else 1.0
    if a.name == "trpo":
        algo, trained = trpo, lambda p: p.value
        hp = trpo.TRPOHyper(
            max_kl=a.max_kl,
            cg_damping=a.cg_damping,
            entropy_cost=e.entropy_cost,
            lam=lam,
            backtrack_coef=a.backtrack_coef,
            normalize_advantage=a.normalize_advantage,
            kl_on_demos=a.kl_on_demos,
            cg_iters=a.cg_iters,
            max_backtracks=a.max_backtracks,
            num_epochs=a.value_epochs,
            num_minibatches=sched.num_minibatches,
        )
    else:
        algo, trained = ppo, lambda p: p
        hp = ppo.PPOHyper(
            clip_eps=a.clip_eps,
            value_cost=a.value_cost,
            entropy_cost=e.entropy_cost,
            lam=lam,
            normalize_advantage=a.normalize_advantage,
            num_epochs=e.num_updates_per_batch,
            num_minibatches=sched.num_minibatches,
            demo_batch_size=m.demo_batch_size,
        )
    train_env = training_env(env, sched.episode_length, e.action_repeat)
    test_env = eval_env(env, sched.episode_length, e.action_repeat)
    rollout_length = sched.num_unrolls * sched.unroll_length
    eval_steps = -(-sched.episode_length // e.action_repeat)

    def init(key: jax.Array) -> TrainState:
        key = raw_key(key)
        key, k_params, k_env = jax.random.split(key, 3)
        params = networks.init(k_params)
        env_state = jax.vmap(train_env.reset)(jax.random.split(k_env, sched.num_envs))
        return TrainState(
            params=params,
            opt_state=optimizer.init(trained(params)),
            normalizer=norm.init(env.observation_size),
            env_state=env_state,
            key=key,
            iteration=jnp.zeros((), jnp.int32),
        )

    def demo_weights(params: Params, stats: norm.RunningStats):
        """Eqs. 5-7 for every demo instance; V is converted from the critic's scaled units."""
        v = networks.values(params, stats, inst.observations) / e.reward_scaling
        w = weighting.demo_weights(inst.q, v, form, m.delta)
        per_traj = weighting.trajectory_means(w, inst.traj_index, inst.num_trajectories)
        stats_out = dict(
            demo_weight_mean=w.mean(),
            demo_weight_pos_frac=(w > 0).mean(),
            demo_gain_mean=(inst.q - v).mean(),
            demo_auroc=jnp.asarray(jnp.nan)
            if inst.noisy is None
            else weighting.auroc(per_traj, ~inst.noisy),
        )
        return ppo.DemoBatch(inst.observations, inst.actions, w), stats_out

    def iteration(state: TrainState) -> tuple[TrainState, Metrics]:
        key, k_roll, k_update = jax.random.split(state.key, 3)
        env_state, tr = rollout_lib.rollout(
            train_env, networks, state.params, state.normalizer, state.env_state, k_roll, rollout_length
        )
        stats = norm.update(state.normalizer, tr.obs)
        values = networks.values(state.params, stats, tr.obs)
        next_values = networks.values(state.params, stats, tr.next_obs)
        advantages, targets = rollout_lib.gae(
            tr.reward * e.reward_scaling, values, next_values, tr.done, tr.truncation, e.discounting, a.gae_lambda
        )
        flat = lambda x: x.reshape((-1,) + x.shape[2:])
        batch = ppo.Batch(flat(tr.obs), flat(tr.raw_action), flat(tr.log_prob), flat(advantages), flat(targets))
        metrics: Metrics = {}
        demo_batch = None
        if inst is not None:
            demo_batch, demo_metrics = demo_weights(state.params, stats)
            metrics.update(demo_metrics)
        params, opt_state, loss_metrics = algo.update(
            state.params, state.opt_state, optimizer, networks, stats, hp, batch, demo_batch, k_update
        )
        episodes = tr.done.sum()
        metrics.update(loss_metrics)
        metrics["train_episode_return"] = jnp.where(
            episodes > 0, (tr.episode_return * tr.done).sum() / jnp.maximum(episodes, 1), jnp.nan
        )
        metrics["train_episodes"] = episodes
        metrics[guard.METRIC] = guard.first_nonfinite(metrics, opt_state, params, stats)
        new_state = TrainState(params, opt_state, stats, env_state, key, state.iteration + 1)
        return new_state, metrics

    def evaluate_params(params: Params, stats: norm.RunningStats, key: jax.Array) -> Metrics:
        """Deterministic policy (tanh of the mean) for one episode in each of `num_eval_envs` envs."""
        env_state = jax.vmap(test_env.reset)(jax.random.split(key, sched.num_eval_envs))
        step_fn = jax.vmap(test_env.step)

        def step(carry, _):
            env_state, ret, length, active = carry
            loc, _ = networks.dist(params, stats, env_state.obs)
            env_state = step_fn(env_state, jnp.tanh(loc))
            ret = ret + jnp.where(active, env_state.reward, 0.0)
            length = length + active
            active = active & (env_state.done == 0)
            return (env_state, ret, length, active), None

        zeros = jnp.zeros(sched.num_eval_envs)
        carry = (env_state, zeros, zeros, jnp.ones(sched.num_eval_envs, bool))
        (_, ret, length, _), _ = jax.lax.scan(step, carry, None, length=eval_steps)
        return dict(eval_return=ret.mean(), eval_return_std=ret.std(), eval_length=length.mean() * e.action_repeat)

    def evaluate(state: TrainState) -> tuple[TrainState, Metrics]:
        """`evaluate_params` on the state's policy, with a key drawn from the state."""
        key, k_eval = jax.random.split(state.key)
        return state.replace(key=key), evaluate_params(state.params, state.normalizer, k_eval)

    def iterations(state: TrainState) -> tuple[TrainState, Metrics]:
        return jax.lax.scan(lambda s, _: iteration(s), state, None, length=sched.iters_per_eval)

    def chunk(state: TrainState) -> tuple[TrainState, tuple[Metrics, Metrics]]:
        state, metrics = iterations(state)
        state, eval_metrics = evaluate(state)
        return state, (metrics, eval_metrics)

    def train(key: jax.Array) -> tuple[TrainState, Metrics]:
        state = init(key)
        state, (per_iter, per_eval) = jax.lax.scan(lambda s, _: chunk(s), state, None, length=sched.num_evals)
        per_iter = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), per_iter)
        return state, {"iteration": per_iter, "eval": per_eval}

    return Trainer(cfg, sched, networks, init, iteration, iterations, evaluate, evaluate_params, chunk, train)


def make_train_fn(cfg: Any, env: Env, demos: Optional[Any] = None) -> Callable[[jax.Array], tuple[TrainState, Metrics]]:
    """`train_fn(key) -> (TrainState, metrics)`: a whole run, pure, `jit`- and `vmap`-able.

    `metrics["iteration"][name]` has one entry per iteration (losses, approx KL, training
    episode return, demo-weight mean, fraction w > 0, AUROC of per-trajectory mean weights for
    clean vs noisy trajectories); `metrics["eval"][name]` one per evaluation, taken after every
    `schedule.iters_per_eval` iterations.
    """
    return make_trainer(cfg, env, demos).train
