"""Where LbA loses its pre-trained policy: evaluate it after pre-training and after 1-24
iterations with the parameters and the observation statistics of either time.

    PYTHONPATH=. python experiments/results/table_inverted_pendulum_trpo_cpu_20261217/lba_diagnosis.py \
        trpo method.freeze_statistics=false
"""

import sys

import jax

from lfnd_jax import config
from lfnd_jax.envs import make_env
from lfnd_jax.trainer import make_trainer

algo, extra = sys.argv[1], sys.argv[2:]
cfg, _ = config.resolve_size(
    config.compose_checked(["method=lba", f"algo={algo}", "env=inverted_pendulum", "size=cpu", "num_timesteps=3e5"] + extra)
)
trainer = make_trainer(cfg, make_env("inverted_pendulum"), "inverted_pendulum")
init, iteration, evaluate = jax.jit(trainer.init), jax.jit(trainer.iteration), jax.jit(trainer.evaluate_params)
eval_key = jax.random.PRNGKey(0)
score = lambda params, stats: float(evaluate(params, stats, eval_key)["eval_return"])
for seed in range(3):
    state = start = init(jax.random.PRNGKey(seed), trainer.demos)
    lines = [f"seed {seed}: after pre-training {score(start.params, start.normalizer):.0f}"]
    for n in range(1, 25):
        state, _ = iteration(state, trainer.demos)
        if n in (1, 2, 4, 8, 24):
            lines.append(
                f"iteration {n}: now {score(state.params, state.normalizer):.0f} | pre-trained params, "
                f"current statistics {score(start.params, state.normalizer):.0f} | current params, "
                f"pre-training statistics {score(state.params, start.normalizer):.0f}"
            )
    print("\n  ".join(lines), flush=True)
