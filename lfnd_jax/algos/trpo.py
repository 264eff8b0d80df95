"""One TRPO update on the LfND joint objective: a natural-gradient policy step, then Adam on the critic.

The paper's Eq. 3 (Schulman et al. 2015):

    l_e(theta) = -E[pi_theta(a|s) / pi_old(a|s) * A],   s.t.  E[KL(pi_old(.|s) || pi_theta(.|s))] <= beta.

The method's objective is `l_e` for `rl` and `l_d + lam * l_e` (Eq. 1, `l_d` the weighted demo NLL
of Eq. 2 over *all* demo instances) for `lfnd` / `lfnd_now`. The trust region covers every state the
objective is evaluated at: with demos (and `kl_on_demos`, the default) the constrained quantity is
the mean KL over the agent's states plus the mean KL over the (valid) demo states, so each is <= beta.
The paper's Eq. 3 constrains the agent's states only (`kl_on_demos=False`); then `l_d`'s gradient
lies mostly where that Fisher is (near) zero, the natural step there is bounded by the damping
alone, and the line search has to cut it by 2^5-2^8 (measured on inverted_pendulum).
One step:

1. `g`, the gradient of the objective at theta_old; `x = CG(F, -g)` with `F` the Fisher of the
   mean KL (Hessian at theta_old), applied as Fisher-vector products, never materialised;
2. `step = sqrt(2 beta / x^T (F + damping) x) * x`, the step along `x` whose quadratic KL model is beta;
3. backtracking: the first of `coef**k * step`, k = 0..max_backtracks-1, whose measured mean KL is
   <= beta and whose objective is lower than theta_old's; if none is, the policy stays exactly as it was.

The critic is a separate network: `num_epochs` x `num_minibatches` Adam steps on the value loss,
against the same GAE targets PPO uses. Everything is `lax` loops: one XLA program under `jit`.
"""

from __future__ import annotations

from typing import Callable, Optional

import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.flatten_util import ravel_pytree

from lfnd_jax import distributions as dist
from lfnd_jax import losses
from lfnd_jax.algos.ppo import Batch, DemoBatch, shuffled_minibatches
from lfnd_jax.networks import Networks, Params
from lfnd_jax.normalize import RunningStats

Metrics = dict
CG_RESIDUAL_TOL = 1e-5  # stop CG once ||r|| <= this: OpenAI baselines' r.r < 1e-10


@struct.dataclass
class TRPOHyper:
    max_kl: float  # beta of Eq. 3: the trust region's radius in mean KL
    cg_damping: float  # F + damping * I keeps CG well posed where F is (near) singular
    entropy_cost: float
    lam: float  # the joint loss's lambda (Eq. 1)
    backtrack_coef: float
    normalize_advantage: bool = struct.field(pytree_node=False)
    kl_on_demos: bool = struct.field(pytree_node=False)  # constrain the KL on the demo states too
    cg_iters: int = struct.field(pytree_node=False)
    max_backtracks: int = struct.field(pytree_node=False)
    num_epochs: int = struct.field(pytree_node=False)  # critic epochs
    num_minibatches: int = struct.field(pytree_node=False)  # critic minibatches per epoch
    demo_fits_scale: bool = struct.field(pytree_node=False, default=True)  # the demo NLL's gradient reaches the policy's scale


def conjugate_gradient(
    fvp: Callable[[jax.Array], jax.Array], b: jax.Array, iters: int, residual_tol: float
) -> tuple[jax.Array, jax.Array]:
    """Solve `A x = b` for symmetric positive-definite `A` given only `v -> A v`.

    At most `iters` CG iterations from x = 0 (a `lax.while_loop`), stopping early once the
    residual norm ||b - A x|| is <= `residual_tol`. Returns (x, final residual norm).
    """

    def cond(c):
        i, _, _, _, rr = c
        return (i < iters) & (rr > residual_tol**2)

    def body(c):
        i, x, r, p, rr = c
        ap = fvp(p)
        alpha = rr / jnp.vdot(p, ap)
        x = x + alpha * p
        r = r - alpha * ap
        rr_new = jnp.vdot(r, r)
        p = r + (rr_new / rr) * p
        return i + 1, x, r, p, rr_new

    init = (jnp.zeros((), jnp.int32), jnp.zeros_like(b), b, b, jnp.vdot(b, b))
    _, x, _, _, rr = jax.lax.while_loop(cond, body, init)
    return x, jnp.sqrt(rr)


def fisher_vector_product(
    kl_fn: Callable[[jax.Array], jax.Array], theta_old: jax.Array, damping: float
) -> Callable[[jax.Array], jax.Array]:
    """`v -> F v + damping * v`, with F the Hessian of `kl_fn` (mean KL(pi_old || pi_theta)) at theta_old.

    Forward-over-reverse: the JVP of `jax.grad(kl_fn)`, linearised once so each CG iteration
    reuses the primal pass. At theta_old the KL's gradient is zero, so this Hessian is exactly the
    Fisher information of the policy over the states `kl_fn` averages over.
    """
    _, hvp = jax.linearize(jax.grad(kl_fn), theta_old)
    return lambda v: hvp(v) + damping * v


def line_search(
    objective: Callable[[jax.Array], jax.Array],
    kl_fn: Callable[[jax.Array], jax.Array],
    theta_old: jax.Array,
    step: jax.Array,
    hp: TRPOHyper,
) -> tuple[jax.Array, ...]:
    """Try `theta_old + coef**k * step`, k = 0, 1, ...; accept the first with KL <= beta that improves.

    A `lax.while_loop` over at most `max_backtracks` candidates. theta_old's objective is evaluated
    next to each candidate's (one vmapped call), so "improves" never means two differently
    compiled evaluations rounding apart. Returns (accepted, theta, candidates tried, the last
    candidate's KL, objective and theta_old's objective); `theta` is meaningful only where accepted.
    """

    def cond(c):
        k, accepted = c[0], c[1]
        return (k < hp.max_backtracks) & ~accepted

    def body(c):
        k = c[0]
        theta = theta_old + hp.backtrack_coef**k * step
        before, value = jax.vmap(objective)(jnp.stack([theta_old, theta]))
        kl = kl_fn(theta)
        accepted = jnp.isfinite(value) & jnp.isfinite(kl) & (kl <= hp.max_kl) & (value < before)
        return k + 1, accepted, theta, kl, value, before

    zero = jnp.zeros(())
    init = (jnp.zeros((), jnp.int32), jnp.asarray(False), theta_old, zero, zero, zero)
    tried, accepted, theta, kl, value, before = jax.lax.while_loop(cond, body, init)
    return accepted, theta, tried, kl, value, before


def policy_objective(
    policy_params: dict,
    params: Params,
    networks: Networks,
    stats: RunningStats,
    hp: TRPOHyper,
    batch: Batch,
    advantages: jax.Array,
    demos: Optional[DemoBatch],
) -> tuple[jax.Array, Metrics]:
    """The method's objective at `policy_params`: `l_e` (Eq. 3's surrogate, minus the entropy
    bonus) for `rl`, `l_d + lam * l_e` (Eq. 1) with demos. Returns (objective, metrics)."""
    p = params.replace(policy=policy_params)
    loc, scale = networks.dist(p, stats, batch.obs)
    log_ratio = dist.normal_log_prob(batch.raw_action, loc, scale) - batch.log_prob
    ratio = jnp.exp(log_ratio)
    surrogate = -jnp.mean(ratio * advantages)
    entropy = jnp.mean(dist.entropy(scale))
    env_loss = surrogate - hp.entropy_cost * entropy
    if demos is None:
        demo_loss = jnp.zeros(())
    else:
        dloc, dscale = networks.dist(p, stats, demos.obs)
        demo_log_prob = dist.demo_log_prob(demos.actions, dloc, dscale, hp.demo_fits_scale)
        demo_loss = losses.bc_loss(demo_log_prob, demos.weights, demos.valid)
    total = losses.joint_loss(demo_loss, env_loss, hp.lam)
    metrics = dict(
        loss_policy=surrogate,
        loss_entropy=entropy,
        loss_demo=demo_loss,
        approx_kl=jnp.mean((ratio - 1) - log_ratio),
    )
    return total, metrics


def mean_kl(
    policy_params: dict,
    params: Params,
    networks: Networks,
    stats: RunningStats,
    obs: jax.Array,
    old: tuple[jax.Array, jax.Array],
    valid: Optional[jax.Array] = None,
) -> jax.Array:
    """Mean over `obs` (the `valid` ones, for a padded demo set) of KL(pi_old || pi_theta); `old`
    is pi_old's (loc, scale) there."""
    loc, scale = networks.dist(params.replace(policy=policy_params), stats, obs)
    return losses.masked_mean(dist.kl(old[0], old[1], loc, scale), valid)


def policy_step(
    params: Params,
    networks: Networks,
    stats: RunningStats,
    hp: TRPOHyper,
    batch: Batch,
    demos: Optional[DemoBatch],
) -> tuple[dict, Metrics]:
    """The natural-gradient step with line search (steps 1-3 of the module docstring).

    Returns (policy params, metrics). When the line search accepts nothing the returned policy
    params are the input's, bitwise.
    """
    adv = losses.normalize_advantages(batch.advantages) if hp.normalize_advantage else batch.advantages
    theta_old, unravel = ravel_pytree(params.policy)
    old_dist = lambda obs: jax.tree.map(jax.lax.stop_gradient, networks.dist(params, stats, obs))
    old = old_dist(batch.obs)
    demo_old = old_dist(demos.obs) if demos is not None and hp.kl_on_demos else None

    def objective(theta):
        return policy_objective(unravel(theta), params, networks, stats, hp, batch, adv, demos)

    def kl_fn(theta):
        kl = mean_kl(unravel(theta), params, networks, stats, batch.obs, old)
        if demo_old is not None:
            kl = kl + mean_kl(unravel(theta), params, networks, stats, demos.obs, demo_old, demos.valid)
        return kl

    g, _ = jax.grad(objective, has_aux=True)(theta_old)
    fvp = fisher_vector_product(kl_fn, theta_old, hp.cg_damping)
    x, residual = conjugate_gradient(fvp, -g, hp.cg_iters, CG_RESIDUAL_TOL)
    xfx = jnp.vdot(x, fvp(x))
    step = jnp.where(xfx > 0, jnp.sqrt(2 * hp.max_kl / jnp.where(xfx > 0, xfx, 1.0)), 0.0) * x
    accepted, theta, tried, kl, objective_new, objective_old = line_search(
        lambda t: objective(t)[0], kl_fn, theta_old, step, hp
    )
    policy = jax.tree.map(lambda new, kept: jnp.where(accepted, new, kept), unravel(theta), params.policy)
    _, metrics = policy_objective(policy, params, networks, stats, hp, batch, adv, demos)
    metrics.update(
        kl=jnp.where(accepted, kl, 0.0),
        line_search_steps=tried,
        line_search_accepted=accepted.astype(jnp.float32),
        cg_residual=residual,
        surrogate_improvement=jnp.where(accepted, objective_old - objective_new, 0.0),
        objective=jnp.where(accepted, objective_new, objective_old),
    )
    return policy, metrics


def critic_update(
    params: Params,
    opt_state: optax.OptState,
    optimizer: optax.GradientTransformation,
    networks: Networks,
    stats: RunningStats,
    hp: TRPOHyper,
    batch: Batch,
    key: jax.Array,
) -> tuple[dict, optax.OptState, jax.Array]:
    """`num_epochs` passes of shuffled minibatches of Adam on the value loss; the optimizer's
    state covers the value params only. Returns (value params, opt_state, mean value loss)."""
    def value_loss(value_params, mb):
        return losses.value_loss(networks.values(params.replace(value=value_params), stats, mb.obs), mb.targets)

    def sgd_step(carry, mb):
        value_params, opt_state = carry
        loss, grads = jax.value_and_grad(value_loss)(value_params, mb)
        updates, opt_state = optimizer.update(grads, opt_state, value_params)
        return (optax.apply_updates(value_params, updates), opt_state), loss

    def epoch(carry, epoch_key):
        return jax.lax.scan(sgd_step, carry, shuffled_minibatches(epoch_key, batch, hp.num_minibatches))

    (value_params, opt_state), loss = jax.lax.scan(epoch, (params.value, opt_state), jax.random.split(key, hp.num_epochs))
    return value_params, opt_state, loss.mean()


def update(
    params: Params,
    opt_state: optax.OptState,
    optimizer: optax.GradientTransformation,
    networks: Networks,
    stats: RunningStats,
    hp: TRPOHyper,
    batch: Batch,
    demos: Optional[DemoBatch],
    key: jax.Array,
) -> tuple[Params, optax.OptState, Metrics]:
    """One TRPO policy step on the method's objective, then the critic's Adam epochs.

    Same call shape as `ppo.update`; `opt_state` is the critic optimizer's (value params only) and
    `demos` holds all the set's instances (padded: only the valid ones count). Returns (params,
    opt_state, metrics): `kl` (the constrained mean KL of the accepted step, 0 if none),
    `line_search_steps` (candidates tried), `line_search_accepted`, `cg_residual`,
    `surrogate_improvement` (objective before minus after), `objective`, and PPO's `loss_*` /
    `approx_kl` (no `clip_frac`) taken at the updated policy; `loss_value` is the critic's mean
    over its steps and `loss_total` the policy objective plus `loss_value`.
    """
    policy, metrics = policy_step(params, networks, stats, hp, batch, demos)
    value, opt_state, v_loss = critic_update(params, opt_state, optimizer, networks, stats, hp, batch, key)
    metrics.update(loss_value=v_loss, loss_total=metrics["objective"] + v_loss)
    return Params(policy=policy, value=value), opt_state, metrics
