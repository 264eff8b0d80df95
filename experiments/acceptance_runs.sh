#!/usr/bin/env bash
# The GPU runs that issues 4 and 5 are accepted on, as processes side by side on one accelerator
# (LFND_GPU_SHARE, default 0.9, of its memory split between them), all stopped within SECONDS so
# that one device command (10 minutes at most) holds them:
#   OUT/table/walker2d_ppo/       the six table methods x PPO, 3 seeds vmapped (issue 5);
#   OUT/trpo/{walker2d,hopper}_trpo/  TRPO and LfND-TRPO, 3 seeds vmapped (issue 4);
#   OUT/experts/humanoidstandup/  with `with_experts` only: a GPU expert + immature policies and
#                                 demo set to replace the CPU-trained ones shipped (training stops
#                                 SECONDS - 270 s after it starts, then evaluates;
#                                 algo.policy_scale=state, as the five GPU experts).
# The sweeps skip variants whose JSON is already in OUT, so a second command with the same OUT
# (a copy of the first's files) finishes what the first could not.
# Usage: experiments/acceptance_runs.sh SECONDS OUT [with_experts]
# On the device tool, OUT must lie outside $OUT (which brings back 8 files, 2 folders deep at
# most): `... 540 /tmp/acc; tar czf $OUT/acc.tgz -C /tmp acc` (experiments/README.md).
set -u
. "$(dirname "$0")/launch.sh"
usage="usage: $0 SECONDS OUT [with_experts]"
[ $# -ge 2 ] && [ $# -le 3 ] || { echo "$usage" >&2; exit 2; }
T=$1 out=$2
experts=${3:-}
# procs: the processes side by side; least: the smallest SECONDS (the expert trains for SECONDS - 270).
case "$experts" in
  "") procs=3 least=60 ;;
  with_experts) procs=4 least=300 ;;
  *) echo "$0: unknown third argument '$experts' (only 'with_experts' is known); $usage" >&2; exit 2 ;;
esac
case "$T" in
  '' | *[!0-9]*) echo "$0: SECONDS must be a whole number of seconds, got '$T'; $usage" >&2; exit 2 ;;
esac
[ "$T" -ge "$least" ] || { echo "$0: SECONDS must be at least $least${experts:+ with $experts}, got $T; $usage" >&2; exit 2; }
share=$(memory_share $procs)
mkdir -p "$out/experts" "$out/table" "$out/trpo"
export XLA_PYTHON_CLIENT_MEM_FRACTION=$share PYTHONUNBUFFERED=1
sweep_sizes=(size=gpu size.num_minibatches=8 num_timesteps=2e6 size.num_evals=20 size.num_eval_envs=64)
if [ "$experts" = with_experts ]; then
  LFND_GPU_SHARE=$share timeout $((T - 5)) "$(dirname "$0")/make_demo_sets.sh" "$out/experts" humanoidstandup -- \
    size=gpu size.num_envs=16384 num_timesteps=6e7 algo.policy_scale=state time_budget_s=$((T - 270)) >"$out/experts/make.log" 2>&1 &
fi
timeout $((T - 15)) python3 -m experiments.sweep study=table env=walker2d algo=ppo seeds=3 out="$out/table" -- \
  "${sweep_sizes[@]}" size.num_envs=1024 size.batch_size=128 >>"$out/table/sweep.log" 2>&1 &
for env in walker2d hopper; do
  timeout $((T - 15)) python3 -m experiments.sweep study=table variants=rl,lfnd env=$env algo=trpo seeds=3 out="$out/trpo" -- \
    "${sweep_sizes[@]}" size.num_envs=512 size.batch_size=64 >>"$out/trpo/sweep_$env.log" 2>&1 &
done
wait_all
exit $FAILED
