"""Policy files: a trained policy's parameters and observation normaliser in one `.msgpack`.

What demonstration sources (expert, immature snapshot) and `final_policy.msgpack` in a run
directory are stored as. Only the policy network is kept: a demo source never needs the critic.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Union

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from lfnd_jax import normalize as norm
from lfnd_jax.demos import DemoError
from lfnd_jax.distributions import loc_scale, sample
from lfnd_jax.files import write_atomic
from lfnd_jax.networks import MLP, policy_mlp


@dataclass(frozen=True)
class Policy:
    """A loaded policy: its MLP, parameters, normaliser and provenance."""

    module: MLP
    params: dict
    normalizer: norm.RunningStats
    meta: dict

    def dist(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        return loc_scale(self.module.apply(self.params, norm.normalize(self.normalizer, obs)))

    def act_fn(self, deterministic: bool = False) -> Callable[[jax.Array, jax.Array], jax.Array]:
        """`(obs, key) -> action in [-1, 1]`: tanh of the mean, or of a sample."""

        def act(obs: jax.Array, key: jax.Array) -> jax.Array:
            loc, scale = self.dist(obs)
            return jnp.tanh(loc if deterministic else sample(key, loc, scale))

        return act


def save_policy(path: Union[str, Path], policy_params: dict, normalizer: norm.RunningStats, meta: dict) -> Path:
    """Write policy parameters + normaliser; `meta` must hold obs_size, action_size, hidden_sizes."""
    for key in ("obs_size", "action_size", "hidden_sizes"):
        if key not in meta:
            raise ValueError(f"policy meta needs '{key}'")
    payload = {
        "policy": jax.device_get(policy_params),
        "normalizer": serialization.to_state_dict(jax.device_get(normalizer)),
        "meta": json.dumps(meta),
    }
    return write_atomic(path, serialization.msgpack_serialize(payload))


def load_policy(path: Union[str, Path]) -> Policy:
    """Read a policy file written by `save_policy`; errors name the file."""
    path = Path(path)
    try:
        payload = serialization.msgpack_restore(path.read_bytes())
        meta = json.loads(payload["meta"])
        scale = meta.get("policy_scale", "state")  # files from before the option are all "state"
        module = policy_mlp(meta["hidden_sizes"], int(meta["action_size"]), scale)
        stats = payload["normalizer"]
        normalizer = norm.RunningStats(*(jnp.asarray(np.asarray(stats[k], np.float32)) for k in ("count", "mean", "m2")))
        params = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), payload["policy"])
    except FileNotFoundError:
        raise DemoError(f"{path}: no such policy file") from None
    except Exception as err:  # truncated file, wrong format, missing keys
        raise DemoError(f"{path}: not a policy file ({type(err).__name__}: {err})") from None
    return Policy(module, params, normalizer, meta)
