#!/usr/bin/env bash
# One device-tool command (10-minute limit), everything at once on one GPU:
#   - humanoidstandup's expert + immature policies and default demo set (issue 3), training
#     capped at 270 s so that evaluation and set generation fit;
#   - TRPO and LfND-TRPO on walker2d and hopper, one seed each (issue 4);
#   - walker2d, PPO: the six methods of the paper's tables, 3 seeds vmapped each (issue 5).
# Usage, from the repository root: experiments/results/acceptance_20261214/run.sh OUT
# The variables below can be set from outside for a toy try on the CPU, e.g.
#   EXPERT_ENV=inverted_pendulum TRPO_ENVS=inverted_pendulum TABLE_ENV=inverted_pendulum \
#   EXPERT_SIZE="size=tiny env.backend=generalized" RUN_SIZE="size=tiny env.backend=generalized" \
#   TRPO_STEPS=2e4 TABLE_STEPS=2e4 experiments/results/acceptance_20261214/run.sh /tmp/acc
set -u
out=$1
mkdir -p "$out"
EXPERT_ENV=${EXPERT_ENV:-humanoidstandup}
EXPERT_SIZE=${EXPERT_SIZE:-size=gpu size.num_envs=16384 num_timesteps=6e7 time_budget_s=270}
TRPO_ENVS=${TRPO_ENVS:-walker2d hopper}
TABLE_ENV=${TABLE_ENV:-walker2d}
# 2048 envs x 20 steps = 40,960 env steps per iteration (brax's layout has 655,360).
RUN_SIZE=${RUN_SIZE:-size=gpu size.batch_size=256 size.num_minibatches=8}
TRPO_STEPS=${TRPO_STEPS:-4e6}
TABLE_STEPS=${TABLE_STEPS:-3e6}
(nvidia-smi -L || echo "no nvidia-smi") >"$out/device.txt" 2>&1

LFND_GPU_SHARE=0.3 timeout 545 experiments/make_demo_sets.sh "$out/experts" "$EXPERT_ENV" -- \
  $EXPERT_SIZE >"$out/experts.log" 2>&1 &

trpo_runs=()
for env in $TRPO_ENVS; do
  trpo_runs+=("trpo_$env:env=$env method=rl" "lfnd_trpo_$env:env=$env method=lfnd")
done
LFND_GPU_SHARE=0.3 timeout 520 experiments/parallel_runs.sh "$out/trpo" "${trpo_runs[@]}" \
  -- algo=trpo $RUN_SIZE num_timesteps=$TRPO_STEPS size.num_evals=6 >"$out/trpo.log" 2>&1 &

for variant in rl lfnd lfnd_now il lba pofd; do
  XLA_PYTHON_CLIENT_MEM_FRACTION=0.05 PYTHONUNBUFFERED=1 timeout 520 python3 -m experiments.sweep \
    study=table env="$TABLE_ENV" algo=ppo seeds=3 variants=$variant out="$out/table" \
    -- $RUN_SIZE num_timesteps=$TABLE_STEPS size.num_evals=6 >"$out/table_$variant.log" 2>&1 &
done
wait
python3 -m experiments.summarize "$out/trpo" >>"$out/trpo.log" 2>&1
python3 -m experiments.report "$out/table" >"$out/report.log" 2>&1
echo "done"
