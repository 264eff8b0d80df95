"""Loss terms as plain functions of arrays (the paper's Eqs. 1, 2 and 4; the baselines' BC and POfD terms)."""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp


def ppo_clip_loss(log_prob: jax.Array, old_log_prob: jax.Array, advantages: jax.Array, clip_eps: float):
    """PPO's clipped surrogate (Eq. 4), negated: -E[min(r A, clip(r, 1-eps, 1+eps) A)].

    Returns (loss, fraction of clipped ratios, approximate KL(old || new)).
    """
    log_ratio = log_prob - old_log_prob
    ratio = jnp.exp(log_ratio)
    surrogate = jnp.minimum(ratio * advantages, jnp.clip(ratio, 1 - clip_eps, 1 + clip_eps) * advantages)
    clip_frac = jnp.mean((jnp.abs(ratio - 1) > clip_eps).astype(jnp.float32))
    approx_kl = jnp.mean((ratio - 1) - log_ratio)
    return -jnp.mean(surrogate), clip_frac, approx_kl


def value_loss(values: jax.Array, targets: jax.Array) -> jax.Array:
    """0.5 * mean squared error of the critic against its GAE return targets."""
    return 0.5 * jnp.mean((values - targets) ** 2)


def masked_mean(x: jax.Array, mask: Optional[jax.Array] = None) -> jax.Array:
    """Mean of `x` over the entries where `mask` is True (a padded demo set's valid instances);
    over all entries when `mask` is None. Masked-out entries never reach the result, nor its gradient."""
    if mask is None:
        return jnp.mean(x)
    return jnp.sum(jnp.where(mask, x, 0.0)) / jnp.sum(mask)


def bc_loss(demo_log_prob: jax.Array, weights: jax.Array, valid: Optional[jax.Array] = None) -> jax.Array:
    """Weighted cross-entropy on demo actions (Eq. 2): mean over instances of -w log pi(a*|s).

    The paper writes a plain sum; dividing by the number of instances makes the loss's scale
    independent of how many demonstrations there are, so lambda means the same for any set.
    `valid` masks a padded set: the mean is over its valid instances only.
    """
    return masked_mean(-weights * demo_log_prob, valid)


def imitation_loss(demo_log_prob: jax.Array, valid: Optional[jax.Array] = None) -> jax.Array:
    """Behaviour cloning (IL, LbA's pre-training): mean over instances of -log pi(a*|s).

    Eq. 2 with every weight 1, i.e. `bc_loss(demo_log_prob, 1)`: every demonstration counts alike.
    `valid` masks a padded set as in `bc_loss`.
    """
    return -masked_mean(demo_log_prob, valid)


def discriminator_loss(agent_logits: jax.Array, demo_logits: jax.Array) -> jax.Array:
    """POfD's discriminator objective (Kang et al. 2018), as a binary cross-entropy to minimise.

    D(s, a) = sigmoid(logit) is the probability that (s, a) came from the agent: the loss is
    -E_agent[log D] - E_demo[log(1 - D)] = mean softplus(-agent_logits) + mean softplus(demo_logits),
    the log-sigmoid form so that no probability is ever rounded to 0 or 1.
    """
    return jnp.mean(jax.nn.softplus(-agent_logits)) + jnp.mean(jax.nn.softplus(demo_logits))


def pofd_reward(reward: jax.Array, disc_logits: jax.Array, lam1: float, eps: float = 1e-6) -> jax.Array:
    """POfD's reshaped reward (Kang et al. 2018): r' = r - lambda_1 * log D(s, a).

    `D = sigmoid(disc_logits)` (the probability that the pair is the agent's), clipped into
    [eps, 1 - eps] in log space, so the bonus -lambda_1 log D lies in [~0, lambda_1 * log(1/eps)]:
    large where a pair looks like a demonstration, ~0 where it is plainly the agent's.
    """
    log_d = jnp.clip(jax.nn.log_sigmoid(disc_logits), jnp.log(eps), jnp.log1p(-eps))
    return reward - lam1 * log_d


def joint_loss(demo_loss: jax.Array, env_loss: jax.Array, lam: float) -> jax.Array:
    """The LfND objective (Eq. 1): l = l_d + lambda * l_e."""
    return demo_loss + lam * env_loss


def normalize_advantages(advantages: jax.Array) -> jax.Array:
    return (advantages - advantages.mean()) / (advantages.std() + 1e-8)
