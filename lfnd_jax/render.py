"""`python -m lfnd_jax.render RUN_DIR [out=policy.html] [checkpoint=STEP] [seed=S]`.

One deterministic episode of a run's policy (as `lfnd_jax.evaluate` loads it) as a Brax HTML
viewer page (`brax.io.html`): open it in a browser (the viewer's scripts load from a CDN).
"""

from __future__ import annotations

import sys
from typing import Optional

import jax
import jax.numpy as jnp
from brax.envs.base import Env
from brax.io import html

from lfnd_jax import compile_cache
from lfnd_jax import config as config_lib
from lfnd_jax.demos import DemoError
from lfnd_jax.envs import eval_env
from lfnd_jax.evaluate import load_run_policy, parse_args
from lfnd_jax.files import write_atomic
from lfnd_jax.policy_io import Policy


def episode_states(env: Env, policy: Policy, episode_length: int, seed: int) -> list:
    """The pipeline states of one deterministic episode, from reset to its first done."""
    wrapped = eval_env(env, episode_length)
    act = policy.act_fn(deterministic=True)

    def step(state, _):
        nstate = wrapped.step(state, act(state.obs, None))
        return nstate, (nstate.pipeline_state, nstate.done)

    first = jax.jit(wrapped.reset)(jax.random.PRNGKey(seed))
    _, (states, done) = jax.jit(lambda s: jax.lax.scan(step, s, None, length=episode_length))(first)
    steps = int(jnp.argmax(done)) + 1 if bool(done.any()) else episode_length
    states = jax.device_get(states)
    return [first.pipeline_state] + [jax.tree.map(lambda x: x[i], states) for i in range(steps)]


def main(argv: Optional[list] = None) -> int:
    """CLI entry point; exit code 2 on bad input, with one line on stderr."""
    compile_cache.use_default()
    try:
        run_dir, opts = parse_args(list(sys.argv[1:] if argv is None else argv), {"out": "policy.html", "checkpoint": None, "seed": 0})
        policy, cfg, env, source = load_run_policy(run_dir, opts["checkpoint"])
        if cfg.env.backend == config_lib.JAX_BACKEND:
            raise config_lib.ConfigError(f"render draws a brax system; env '{cfg.env.name}' is pure JAX (backend jax) and has none")
        states = episode_states(env, policy, config_lib.schedule(cfg).episode_length, opts["seed"])
    except (config_lib.ConfigError, DemoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = write_atomic(opts["out"], html.render(env.sys, states))
    print(f"{out}: {len(states) - 1} steps of {cfg.env.name} ({cfg.env.backend}), policy from {source}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
