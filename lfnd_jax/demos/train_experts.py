"""`python -m lfnd_jax.demos.train_experts env=walker2d size=gpu [trainer overrides] [out=DIR]`.

Trains an expert with our PPO (`method=rl` unless overridden) and keeps a policy snapshot at
every evaluation. The expert is the snapshot with the best eval return; the immature policy is
the snapshot whose eval return is closest to a third of the expert's (the paper's "immature
agent"). Both are written as policy files to DIR (default `lfnd_jax/data/policies/<env>/`),
with their eval returns in the files' meta; the training run directory goes to DIR/run.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import jax

from lfnd_jax.config import ConfigError, compose_config
from lfnd_jax.demos import POLICY_DIR, DemoError
from lfnd_jax.policy_io import save_policy
from lfnd_jax.train import policy_meta, run


def pick_immature(returns: list[float], expert_index: int, fraction: float = 1 / 3) -> int:
    """Index of the snapshot whose return is closest to `fraction` of the expert's."""
    target = fraction * returns[expert_index]
    candidates = [i for i in range(len(returns)) if i != expert_index] or [expert_index]
    return min(candidates, key=lambda i: abs(returns[i] - target))


def train_experts(overrides: list[str], out_dir: Optional[Path] = None) -> dict:
    if not any(o.startswith("method=") for o in overrides):
        overrides = ["method=rl"] + overrides
    cfg = compose_config(overrides)
    out_dir = Path(out_dir or POLICY_DIR / cfg.env.name)
    snapshots: list[dict] = []

    def keep(index, state, metrics):
        policy, normalizer = jax.device_get((state.params.policy, state.normalizer))
        snapshots.append(dict(policy=policy, normalizer=normalizer, **metrics))

    _, summary = run(cfg, out_dir / "run", on_eval=keep)
    returns = [s["eval_return"] for s in snapshots]
    expert = max(range(len(returns)), key=returns.__getitem__)
    immature = pick_immature(returns, expert)
    written = {}
    for role, index in (("expert", expert), ("immature", immature)):
        snap = snapshots[index]
        meta = policy_meta(
            summary, role=role, env_steps=snap["env_steps"], eval_return=snap["eval_return"], eval_return_std=snap["eval_return_std"]
        )
        written[role] = save_policy(out_dir / f"{role}.msgpack", snap["policy"], snap["normalizer"], meta)
        print(f"{role}: snapshot at {snap['env_steps']:,} steps, eval return {snap['eval_return']:.1f} ± {snap['eval_return_std']:.1f} -> {written[role]}")
    return written


def main(argv: Optional[list] = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    out = next((a.split("=", 1)[1] for a in args if a.startswith("out=")), None)
    overrides = [a for a in args if not a.startswith("out=")]
    try:
        train_experts(overrides, Path(out) if out else None)
    except (ConfigError, DemoError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
