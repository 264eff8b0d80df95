"""`make_train_fn`: the whole LfND/PPO/TRPO training run as pure, jittable, vmappable functions.

One training iteration — rollout, observation-statistics update, GAE, demo weights over every
demo instance, the update on the joint loss (`algo=ppo`: all SGD epochs; `algo=trpo`: the
natural-gradient step and the critic's epochs) — is `Trainer.iteration`, a single XLA program
when jitted. `Trainer.chunk` scans `iters_per_eval` iterations and evaluates; `Trainer.train`
scans all chunks, so `jax.jit(jax.vmap(train, in_axes=(0, None)))(keys, demos)` trains several
seeds in one program.

The demonstrations are a run-time argument: `init(key, demos)`, `iteration(state, demos)`,
`iterations`, `chunk` and `train(key, demos)` take a set's `DemoInstances` (`Trainer.instances`
builds them; None for `method=rl`), padded to N * T instances with a validity mask. One compiled
program therefore serves every set of the same N (trajectories) and T (padded length), and
`jax.vmap(..., in_axes=(None, 0))` over stacked instances trains several sets at once. The
same holds for the weighting of `lfnd`/`lfnd_now`: `init` and `train` take an optional
`weighting.WeightSpec` (form index and delta as arrays, kept in `TrainState.weighting`).
`make_train_fn(cfg, env, demos)` keeps the one-set form: `train_fn(key)` on the set it was given.

Methods (`method=`, the README's Methods table) differ in small per-method pieces picked once, when the
trainer is built: what `init` adds (IL: demo observation statistics; LbA: behaviour-cloning
pre-training; POfD: the discriminator), the reward the base algorithm sees (POfD reshapes it),
the demo batch of the joint loss (LfND, LfND-noW), whether the observation statistics run on
(LbA keeps its pre-training's by default) and, for IL, the whole iteration (behaviour cloning on
the demos, no rollout).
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
from lfnd_jax import losses
from lfnd_jax import normalize as norm
from lfnd_jax import pofd
from lfnd_jax import rollout as rollout_lib
from lfnd_jax import weighting
from lfnd_jax.algos import bc, ppo, trpo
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
    disc_params: Any = ()  # method=pofd: the discriminator's params; () (an empty pytree) otherwise
    disc_opt_state: Any = ()  # method=pofd: the discriminator's Adam state; () otherwise
    demo_weight_sum: Any = ()  # lfnd, lfnd_now: each demo instance's weight summed over iterations [N*T] (0 in the padding)
    weighting: Any = ()  # lfnd, lfnd_now: a `weighting.WeightSpec` given to `init` (arrays, so weightings vmap); (): the config's


Demos = Optional[demos_lib.DemoInstances]
Snapshot = tuple  # (params, normalizer, eval key): a policy as `evaluate_snapshots` takes it


@dataclass(frozen=True)
class Trainer:
    """The pure pieces of one run. All take and return pytrees; none touches the host.

    Those that read demonstrations take them as their last argument (`Demos`: a set's
    instances, None for `method=rl`), never from a closure, so the set is data, not program.
    """

    config: config_lib.TrainConfig
    schedule: config_lib.Schedule
    networks: Networks
    demos: Demos  # the instances of the set given to `make_trainer` (None if none, or method=rl)
    instances: Callable[[Any], demos_lib.DemoInstances]  # a set, checked for this env, at this gamma
    init: Callable[..., TrainState]  # (key, demos, weights=None)
    iteration: Callable[[TrainState, Demos], tuple[TrainState, Metrics]]
    iterations: Callable[[TrainState, Demos], tuple[TrainState, Metrics]]  # iters_per_eval of them
    evaluate: Callable[[TrainState], tuple[TrainState, Metrics]]  # draws its key from the state
    evaluate_params: Callable[[Params, norm.RunningStats, jax.Array], Metrics]  # one policy
    evaluate_snapshots: Callable[[Params, norm.RunningStats, jax.Array], Metrics]  # S stacked policies, S keys
    evaluate_in_one_rollout: Callable[[Params, norm.RunningStats, jax.Array], Metrics]  # the accelerators' order
    evaluate_in_turn: Callable[[Params, norm.RunningStats, jax.Array], Metrics]  # the CPU's order, the same figures
    chunk: Callable[[TrainState, Demos], tuple[TrainState, tuple[Metrics, Metrics]]]
    train_chunk: Callable[[TrainState, Demos], tuple[TrainState, tuple[Metrics, Snapshot]]]  # `train`'s step
    train: Callable[..., tuple[TrainState, Metrics]]  # (key, demos, weights=None)


def raw_key(key: jax.Array) -> jax.Array:
    """Accept new-style typed keys and legacy uint32 keys alike (Brax resets need the latter)."""
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        return jax.random.key_data(key)
    return key


def _require_demos(method: str, demos: Any) -> None:
    """A method that learns from demonstrations was given none: say so (a `ConfigError`)."""
    if demos is None and method in config_lib.DEMO_METHODS:
        raise config_lib.ConfigError(f"method={method} needs demonstrations: pass demos=PATH (or a shipped set's name)")


def _instances_fn(cfg: config_lib.TrainConfig, env: Env, episode_length: int) -> Callable[[Any], demos_lib.DemoInstances]:
    """`instances(demos)`: a `Demonstrations`, a shipped set's name or a `.npz` path, validated
    against the env's sizes and the episode length, as padded instances with Q at the env's gamma."""

    def instances(demos: Any) -> demos_lib.DemoInstances:
        if isinstance(demos, demos_lib.Demonstrations):
            demos_lib.check(demos, "demos", env.observation_size, env.action_size, episode_length)
        else:
            demos = demos_lib.load_demos(demos, env.observation_size, env.action_size, episode_length)
        return demos_lib.instances(demos, cfg.env.discounting, episode_length)

    return instances


def _base_algorithm(cfg: config_lib.TrainConfig, sched: config_lib.Schedule, lam: float):
    """(update module, the params its Adam trains, its hyperparameters) for `algo=ppo|trpo`."""
    e, a, m = cfg.env, cfg.algo, cfg.method
    if a.name == "trpo":
        hp = trpo.TRPOHyper(
            max_kl=a.max_kl,
            cg_damping=a.cg_damping,
            entropy_cost=e.entropy_cost,
            lam=lam,
            backtrack_coef=a.backtrack_coef,
            normalize_advantage=a.normalize_advantage,
            kl_on_demos=a.kl_on_demos,
            demo_fits_scale=m.demo_fits_scale,
            cg_iters=a.cg_iters,
            max_backtracks=a.max_backtracks,
            num_epochs=a.value_epochs,
            num_minibatches=sched.num_minibatches,
        )
        return trpo, lambda p: p.value, hp
    hp = ppo.PPOHyper(
        clip_eps=a.clip_eps,
        value_cost=a.value_cost,
        entropy_cost=e.entropy_cost,
        lam=lam,
        normalize_advantage=a.normalize_advantage,
        num_epochs=e.num_updates_per_batch,
        num_minibatches=sched.num_minibatches,
        demo_batch_size=m.demo_batch_size,
        demo_fits_scale=m.demo_fits_scale,
    )
    return ppo, lambda p: p, hp


def make_trainer(cfg: Any, env: Env, demos: Optional[Any] = None) -> Trainer:
    """Build the pure training functions for `cfg` (TrainConfig or Hydra config) on `env`.

    `demos` (optional): a `Demonstrations`, a shipped set's name or a `.npz` path, validated and
    kept as `Trainer.demos` (what `make_train_fn` trains on); ignored by `rl`. Every method in
    `config.DEMO_METHODS` (all but `rl`) needs a set's instances passed to `init` and `iteration`.
    """
    cfg, _ = config_lib.resolve_size(config_lib.to_train_config(cfg))
    sched = config_lib.schedule(cfg)
    e, a, m = cfg.env, cfg.algo, cfg.method
    instances = _instances_fn(cfg, env, sched.episode_length)
    bound = None if demos is None or m.name not in config_lib.DEMO_METHODS else instances(demos)
    form = weighting.method_form(m)

    networks = make_networks(env.observation_size, env.action_size, sched.policy_hidden_sizes, sched.value_hidden_sizes, a.policy_scale)
    # TRPO's Adam trains the critic only, at its own step size; PPO's trains both networks.
    optimizer = optax.adam(a.value_learning_rate if a.name == "trpo" else e.learning_rate)
    if a.max_grad_norm:
        optimizer = optax.chain(optax.clip_by_global_norm(a.max_grad_norm), optimizer)
    lam = m.lam if m.name in config_lib.JOINT_METHODS else 1.0
    algo, trained, hp = _base_algorithm(cfg, sched, lam)
    # Behaviour cloning (IL, LbA's pre-training) trains the policy alone with its own Adam. IL's
    # iteration takes as many Adam steps as the base algorithm's: PPO's epochs x minibatches,
    # TRPO's critic epochs x minibatches (its only Adam steps; its policy takes one CG step).
    bc_optimizer = optax.adam(e.learning_rate)
    bc_steps = (a.value_epochs if a.name == "trpo" else e.num_updates_per_batch) * sched.num_minibatches
    disc = pofd.make_discriminator(env.observation_size, env.action_size, m.d_hidden_sizes)
    d_optimizer = optax.adam(m.d_learning_rate)
    train_env = training_env(env, sched.episode_length, e.action_repeat)
    test_env = eval_env(env, sched.episode_length, e.action_repeat)
    rollout_length = sched.num_unrolls * sched.unroll_length
    eval_steps = -(-sched.episode_length // e.action_repeat)
    if m.name == "pofd" and m.d_steps > sched.num_envs * rollout_length:
        raise config_lib.ConfigError(
            f"method.d_steps ({m.d_steps}) must be <= the pairs of one rollout ({sched.num_envs * rollout_length})"
        )

    def demo_pairs(demos: demos_lib.DemoInstances) -> tuple[jax.Array, jax.Array, jax.Array]:
        """(observations, actions, valid): what behaviour cloning and the discriminator draw from."""
        return demos.observations, demos.actions, demos.valid

    def demo_statistics(demos: demos_lib.DemoInstances) -> norm.RunningStats:
        """Observation statistics of the (valid) demo states (IL's fixed normaliser, LbA's starting one)."""
        return norm.update(norm.init(env.observation_size), demos.observations, demos.valid)

    def init_il(state: TrainState, demos: demos_lib.DemoInstances) -> TrainState:
        return state.replace(normalizer=demo_statistics(demos), opt_state=bc_optimizer.init(state.params.policy))

    def init_lba(state: TrainState, demos: demos_lib.DemoInstances) -> TrainState:
        """`pretrain_steps` of behaviour cloning; the base algorithm's Adam state starts fresh after."""
        key, k_bc = jax.random.split(state.key)
        stats = demo_statistics(demos)
        opt_state = bc_optimizer.init(state.params.policy)
        params, _, _ = bc.update(
            state.params, opt_state, bc_optimizer, networks, stats, *demo_pairs(demos), k_bc, m.pretrain_steps,
            m.demo_batch_size, m.demo_fits_scale,
        )
        return state.replace(params=params, normalizer=stats, key=key)

    def init_pofd(state: TrainState, demos: demos_lib.DemoInstances) -> TrainState:
        key, k_disc = jax.random.split(state.key)
        disc_params = disc.init(k_disc)
        return state.replace(disc_params=disc_params, disc_opt_state=d_optimizer.init(disc_params), key=key)

    def init_joint(state: TrainState, demos: demos_lib.DemoInstances) -> TrainState:
        """`normalize_with_demos`: the observation statistics start from the demo states, so that
        the first rollouts' narrow statistics do not put demo states tens of std away, where the
        fresh policy's scale sits at its floor and the demo NLL is ~1e7 (inverted_pendulum, seed 2
        of `experiments/results/table_inverted_pendulum_ppo_cpu_20261217`)."""
        return state.replace(normalizer=demo_statistics(demos)) if m.normalize_with_demos else state

    inits = {"il": init_il, "lba": init_lba, "pofd": init_pofd, **dict.fromkeys(config_lib.JOINT_METHODS, init_joint)}
    method_init = inits.get(m.name, lambda state, demos: state)

    def init(key: jax.Array, demos: Demos = None, weights: Optional[weighting.WeightSpec] = None) -> TrainState:
        """The state before the first iteration; `weights` (lfnd, lfnd_now) replaces the
        config's weighting, as data: a `vmap` over specs trains several weightings at once."""
        _require_demos(m.name, demos)
        if weights is not None and m.name not in config_lib.JOINT_METHODS:
            raise config_lib.ConfigError(
                f"method={m.name} weighs no demo instances; a weighting applies to: {', '.join(config_lib.JOINT_METHODS)}"
            )
        key = raw_key(key)
        key, k_params, k_env = jax.random.split(key, 3)
        params = networks.init(k_params)
        env_state = jax.vmap(train_env.reset)(jax.random.split(k_env, sched.num_envs))
        state = TrainState(
            params=params,
            opt_state=optimizer.init(trained(params)),
            normalizer=norm.init(env.observation_size),
            env_state=env_state,
            key=key,
            iteration=jnp.zeros((), jnp.int32),
        )
        if m.name in config_lib.JOINT_METHODS:
            state = state.replace(demo_weight_sum=jnp.zeros(demos.q.shape), weighting=() if weights is None else weights)
        return method_init(state, demos)

    def demo_weights(state: TrainState, stats: norm.RunningStats, demos: demos_lib.DemoInstances):
        """Eqs. 5-7 for every demo instance (0 in the padding), and their statistics over the
        valid ones (before `method.unit_mean_weights` rescales the trained ones); V is converted
        from the critic's scaled units. AUROC is NaN for a set without noisy flags (all False:
        no negatives)."""
        v = networks.values(state.params, stats, demos.observations) / e.reward_scaling
        q = weighting.bootstrap_truncated(demos, v, e.discounting) if m.bootstrap_truncated else demos.q
        spec = state.weighting  # the config's form and delta are constants; a given spec is data
        w_form, w_delta = (spec.form, spec.delta) if isinstance(spec, weighting.WeightSpec) else (form, m.delta)
        w = jnp.where(demos.valid, weighting.demo_weights(q, v, w_form, w_delta), 0.0)
        per_traj = weighting.trajectory_means(w, demos.traj_index, demos.num_trajectories, demos.valid)
        mean = lambda x: losses.masked_mean(x, demos.valid)
        trained_w = weighting.unit_mean(w, demos.valid) if m.unit_mean_weights else w
        stats_out = dict(
            demo_weight_mean=mean(w),
            demo_weight_pos_frac=mean(w > 0),
            demo_gain_mean=mean(q - v),
            demo_auroc=weighting.auroc(per_traj, ~demos.noisy),
        )
        return ppo.DemoBatch(demos.observations, demos.actions, trained_w, demos.valid), stats_out

    def no_demos(state: TrainState, stats: norm.RunningStats, demos: Demos) -> tuple[None, Metrics]:
        return None, {}

    demo_batch_fn = demo_weights if m.name in config_lib.JOINT_METHODS else no_demos

    def env_reward(state: TrainState, stats: norm.RunningStats, tr: rollout_lib.Transition, key: jax.Array, demos: Demos):
        return tr.reward, state, {}

    def pofd_reward(
        state: TrainState, stats: norm.RunningStats, tr: rollout_lib.Transition, key: jax.Array, demos: demos_lib.DemoInstances
    ):
        """Train D on this rollout's pairs vs the demos, then reshape the reward with the new D
        (Kang et al.'s order). Returns (raw-unit reward [T, B], state with the new D, metrics)."""
        actions = jnp.tanh(tr.raw_action)
        flat = lambda x: x.reshape((-1, x.shape[-1]))
        agent_pairs = (flat(tr.obs), flat(actions))
        disc_params, disc_opt_state, d_loss = pofd.update(
            disc, state.disc_params, state.disc_opt_state, d_optimizer, stats, agent_pairs, demo_pairs(demos), key,
            m.d_steps,
        )
        reward, metrics = pofd.reshape_reward(disc, disc_params, stats, tr.obs, actions, tr.reward, m.pofd_lambda)
        demo_prob = jax.nn.sigmoid(disc.logits(disc_params, stats, demos.observations, demos.actions))
        metrics.update(disc_loss=d_loss, disc_demo_prob=losses.masked_mean(demo_prob, demos.valid))
        return reward, state.replace(disc_params=disc_params, disc_opt_state=disc_opt_state), metrics

    shape_reward = pofd_reward if m.name == "pofd" else env_reward
    freeze_statistics = m.name == "lba" and m.freeze_statistics  # IL's stay fixed too: it never rolls out

    def rl_iteration(state: TrainState, demos: Demos) -> tuple[TrainState, Metrics]:
        """Rollout, statistics, (reshaped) reward, GAE, (demo weights), the base algorithm's update."""
        key, k_roll, k_update = jax.random.split(state.key, 3)
        env_state, tr = rollout_lib.rollout(
            train_env, networks, state.params, state.normalizer, state.env_state, k_roll, rollout_length
        )
        stats = state.normalizer if freeze_statistics else norm.update(state.normalizer, tr.obs)
        reward, state, metrics = shape_reward(state, stats, tr, jax.random.fold_in(k_update, 1), demos)
        values = networks.values(state.params, stats, tr.obs)
        next_values = networks.values(state.params, stats, tr.next_obs)
        advantages, targets = rollout_lib.gae(
            reward * e.reward_scaling, values, next_values, tr.done, tr.truncation, e.discounting, a.gae_lambda
        )
        flat = lambda x: x.reshape((-1,) + x.shape[2:])
        batch = ppo.Batch(flat(tr.obs), flat(tr.raw_action), flat(tr.log_prob), flat(advantages), flat(targets))
        demo_batch, demo_metrics = demo_batch_fn(state, stats, demos)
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
        new_state = state.replace(
            params=params,
            opt_state=opt_state,
            normalizer=stats,
            env_state=env_state,
            key=key,
            iteration=state.iteration + 1,
            demo_weight_sum=state.demo_weight_sum if demo_batch is None else state.demo_weight_sum + demo_batch.weights,
        )
        return new_state, metrics

    def il_iteration(state: TrainState, demos: demos_lib.DemoInstances) -> tuple[TrainState, Metrics]:
        """IL: `bc_steps` Adam steps of behaviour cloning; no rollout, no env reward, no critic.

        The env state is carried untouched; the curves' x-axis stays the schedule's env steps so
        IL's iterations line up with the other methods' (IL itself interacts with nothing).
        """
        key, k_bc = jax.random.split(state.key)
        params, opt_state, nll = bc.update(
            state.params, state.opt_state, bc_optimizer, networks, state.normalizer, *demo_pairs(demos), k_bc, bc_steps,
            m.demo_batch_size, m.demo_fits_scale,
        )
        metrics = dict(
            loss_total=nll, loss_demo=nll, train_episode_return=jnp.asarray(jnp.nan), train_episodes=jnp.zeros(())
        )
        metrics[guard.METRIC] = guard.first_nonfinite(metrics, opt_state, params, state.normalizer)
        return state.replace(params=params, opt_state=opt_state, key=key, iteration=state.iteration + 1), metrics

    method_iteration = il_iteration if m.name == "il" else rl_iteration

    def iteration(state: TrainState, demos: Demos = None) -> tuple[TrainState, Metrics]:
        _require_demos(m.name, demos)
        return method_iteration(state, demos)

    def evaluate_in_one_rollout(params: Params, stats: norm.RunningStats, keys: jax.Array) -> Metrics:
        """Deterministic policy (tanh of the mean) of each of S snapshots (the leading axis of
        `params`, `stats` and `keys`) for one episode in each of `num_eval_envs` envs; metrics of
        shape (S,).

        All S x num_eval_envs episodes step together in one `while_loop` that stops once every
        episode has ended: an evaluation is as many sequential env steps as its longest episode,
        and early in training, when policies fall within a few dozen steps, that is far fewer than
        the time limit (`eval_steps`). One flat loop computes what a `vmap` of a per-snapshot loop
        would (finished episodes are masked either way), but a `vmap`-ed `while_loop` whose
        predicate differs per snapshot takes JAX several times as long to trace and compile.
        """
        num_snapshots, n = keys.shape[0], sched.num_eval_envs
        env_keys = jax.vmap(lambda k: jax.random.split(k, n))(keys)  # typed keys or raw uint32 ones
        env_state = jax.vmap(test_env.reset)(env_keys.reshape((num_snapshots * n,) + env_keys.shape[2:]))
        step_fn = jax.vmap(test_env.step)
        act = jax.vmap(lambda p, s, obs: jnp.tanh(networks.dist(p, s, obs)[0]))

        def step(carry):
            env_state, ret, length, active, t = carry
            action = act(params, stats, env_state.obs.reshape(num_snapshots, n, -1))
            env_state = step_fn(env_state, action.reshape(num_snapshots * n, -1))
            ret = ret + jnp.where(active, env_state.reward, 0.0)
            length = length + active
            active = active & (env_state.done == 0)
            return env_state, ret, length, active, t + 1

        running = lambda carry: (carry[4] < eval_steps) & carry[3].any()
        zeros = jnp.zeros(num_snapshots * n)
        carry = (env_state, zeros, zeros, jnp.ones(num_snapshots * n, bool), jnp.zeros((), jnp.int32))
        _, ret, length, _, _ = jax.lax.while_loop(running, step, carry)
        ret, length = ret.reshape(num_snapshots, n), length.reshape(num_snapshots, n)
        return dict(eval_return=ret.mean(1), eval_return_std=ret.std(1), eval_length=length.mean(1) * e.action_repeat)

    def evaluate_params(params: Params, stats: norm.RunningStats, key: jax.Array) -> Metrics:
        """`evaluate_in_one_rollout` of one policy: scalar metrics."""
        stacked = jax.tree.map(lambda x: x[None], (params, stats, key))
        return jax.tree.map(lambda x: x[0], evaluate_in_one_rollout(*stacked))

    def evaluate_in_turn(params: Params, stats: norm.RunningStats, keys: jax.Array) -> Metrics:
        """`evaluate_in_one_rollout`'s figures, one snapshot after another (a `lax.map` of
        `evaluate_params`): each evaluation stops at its own longest episode instead of all of
        them stepping (masked) until the longest of any snapshot's, which is the cheaper order
        where an env step costs at least in proportion to the envs stepped (the CPU; MJX's
        step there grows faster than its batch, `experiments.programs.batched`)."""
        return jax.lax.map(lambda snapshot: evaluate_params(*snapshot), (params, stats, keys))

    def evaluate_snapshots(params: Params, stats: norm.RunningStats, keys: jax.Array) -> Metrics:
        """S snapshots' evaluations in the order that is cheaper on the default backend: in turn on
        the CPU, in one rollout elsewhere (on a GPU an MJX step takes about as long for a few envs
        as for thousands)."""
        order = evaluate_in_turn if jax.default_backend() == "cpu" else evaluate_in_one_rollout
        return order(params, stats, keys)

    def eval_key(state: TrainState) -> tuple[TrainState, jax.Array]:
        key, k_eval = jax.random.split(state.key)
        return state.replace(key=key), k_eval

    def evaluate(state: TrainState) -> tuple[TrainState, Metrics]:
        """`evaluate_params` on the state's policy, with a key drawn from the state."""
        state, k_eval = eval_key(state)
        return state, evaluate_params(state.params, state.normalizer, k_eval)

    def iterations(state: TrainState, demos: Demos = None) -> tuple[TrainState, Metrics]:
        return jax.lax.scan(lambda s, _: iteration(s, demos), state, None, length=sched.iters_per_eval)

    def chunk(state: TrainState, demos: Demos = None) -> tuple[TrainState, tuple[Metrics, Metrics]]:
        state, metrics = iterations(state, demos)
        state, eval_metrics = evaluate(state)
        return state, (metrics, eval_metrics)

    def train_chunk(state: TrainState, demos: Demos = None) -> tuple[TrainState, tuple[Metrics, Snapshot]]:
        """`iterations`, then the policy as `evaluate_snapshots` takes it, with its eval key
        (`train`'s step; a host loop of it, the snapshots evaluated at the end, is `train`)."""
        state, metrics = iterations(state, demos)
        state, k_eval = eval_key(state)
        return state, (metrics, (state.params, state.normalizer, k_eval))

    def train(key: jax.Array, demos: Demos = None, weights: Optional[weighting.WeightSpec] = None) -> tuple[TrainState, Metrics]:
        """A whole run on `demos` (with `weights` as `init`'s); metrics as `make_train_fn`'s,
        the same as a loop of `chunk`.

        The policy after every `iters_per_eval` iterations is kept, and all of them are evaluated
        after training (`evaluate_snapshots`): an evaluation is up to `episode_length` sequential
        env steps (often more than the training between two of them), and on a GPU the
        simulator's step takes about as long for a few envs as for thousands, so all evaluations
        step together in one rollout. On the CPU, where it does not, they run in turn: on
        the 2-core development CPU a 1-seed walker2d sweep (`variants=rl size=cpu
        num_timesteps=3e5`, compile excluded) ran in 148.3 s with the one rollout and in 73.8 s
        in turn (2026-12-18, two commands minutes apart).
        """
        state = init(key, demos, weights)
        state, (per_iter, snapshots) = jax.lax.scan(lambda s, _: train_chunk(s, demos), state, None, length=sched.num_evals)
        per_eval = evaluate_snapshots(*snapshots)
        per_iter = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), per_iter)
        return state, {"iteration": per_iter, "eval": per_eval}

    return Trainer(
        cfg, sched, networks, bound, instances, init, iteration, iterations, evaluate, evaluate_params,
        evaluate_snapshots, evaluate_in_one_rollout, evaluate_in_turn, chunk, train_chunk, train,
    )


def make_train_fn(cfg: Any, env: Env, demos: Optional[Any] = None) -> Callable[[jax.Array], tuple[TrainState, Metrics]]:
    """`train_fn(key) -> (TrainState, metrics)`: a whole run on `demos`, pure, `jit`- and `vmap`-able.

    `demos` as `make_trainer`'s, required by every method but `rl`; `train_fn` closes over its
    instances (a new set compiles a new program: `Trainer.train(key, demos)` takes them as an
    argument instead). `metrics["iteration"][name]` has one entry per iteration (losses, approx
    KL, training episode return, demo-weight mean, fraction w > 0, AUROC of per-trajectory mean
    weights for clean vs noisy trajectories); `metrics["eval"][name]` one per evaluation, taken
    after every `schedule.iters_per_eval` iterations.
    """
    trainer = make_trainer(cfg, env, demos)
    _require_demos(trainer.config.method.name, trainer.demos)

    def train_fn(key: jax.Array) -> tuple[TrainState, Metrics]:
        return trainer.train(key, trainer.demos)

    return train_fn
