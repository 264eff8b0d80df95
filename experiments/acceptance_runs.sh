#!/usr/bin/env bash
# The GPU runs that issues 4 and 5 are accepted on, as processes side by side on one accelerator
# (LFND_GPU_SHARE, default 0.9, of its memory split between them), all stopped within SECONDS so
# that one device command (10 minutes at most) holds them. PART picks them:
#   table:  OUT/table/walker2d_ppo/       the six table methods x PPO, 3 seeds vmapped (issue 5), as
#           two processes: PPO, IL, LbA and POfD in one, LfND-noW and LfND (one program) in the other;
#   trpo:   OUT/trpo/{walker2d,hopper}_trpo/  TRPO and LfND-TRPO, 3 seeds vmapped (issue 4), one
#           process per env;
#   all (the default): table and trpo side by side;
#   with_experts: all, and OUT/experts/humanoidstandup/, a GPU expert + immature policies and demo
#           set to replace the CPU-trained ones shipped (training stops SECONDS - 270 s after it
#           starts, then evaluates; algo.policy_scale=state, as the five GPU experts).
# The sweeps are table_cells.sh's (its sizes, deadline_s = SECONDS - 25 and eval_reserve_s =
# 30 s a cell (60 for humanoidstandup's), >= 70; logs
# OUT/{table,trpo}/sweep_<env>_<algo>_<variants>.log). They skip variants whose JSON is
# complete in OUT, so a second command with the same OUT (a copy of the first's files) finishes
# what the first could not, with all the time for the rest.
# Usage: experiments/acceptance_runs.sh SECONDS OUT [all|table|trpo|with_experts]
# On the device tool, OUT must lie outside $OUT (which brings back 8 files, 2 folders deep at
# most): `... 540 /tmp/acc trpo; tar czf $OUT/acc.tgz -C /tmp acc` (experiments/README.md).
set -u
. "$(dirname "$0")/launch.sh"
usage="usage: $0 SECONDS OUT [all|table|trpo|with_experts]"
[ $# -ge 2 ] && [ $# -le 3 ] || { echo "$usage" >&2; exit 2; }
T=$1 out=$2
part=${3:-all}
# procs: the memory shares (one per process; humanoidstandup's expert at 16384 envs takes two);
# least: the smallest SECONDS (the table's first process runs four programs; the expert trains
# for SECONDS - 270).
case "$part" in
  all) procs=4 least=420 ;;
  table) procs=2 least=420 ;;
  trpo) procs=2 least=300 ;;
  with_experts) procs=6 least=420 ;;
  *) echo "$0: unknown third argument '$part' (all, table, trpo or with_experts); $usage" >&2; exit 2 ;;
esac
case "$T" in
  '' | *[!0-9]*) echo "$0: SECONDS must be a whole number of seconds, got '$T'; $usage" >&2; exit 2 ;;
esac
[ "$T" -ge "$least" ] || { echo "$0: SECONDS must be at least $least for $part, got $T; $usage" >&2; exit 2; }
two_shares=$(memory_share $((procs / 2)))
mkdir -p "$out"
export PYTHONUNBUFFERED=1
cells="$(dirname "$0")/table_cells.sh"
if [ "$part" = with_experts ]; then
  mkdir -p "$out/experts"
  LFND_GPU_SHARE=$two_shares timeout $((T - 5)) "$(dirname "$0")/make_demo_sets.sh" "$out/experts" humanoidstandup -- \
    size=gpu size.num_envs=16384 num_timesteps=6e7 algo.policy_scale=state time_budget_s=$((T - 270)) >"$out/experts/make.log" 2>&1 &
fi
if [ "$part" != trpo ]; then
  LFND_GPU_SHARE=$two_shares LFND_SEEDS=3 bash "$cells" "$T" "$out/table" walker2d:ppo:rl,il,lba,pofd walker2d:ppo:lfnd_now,lfnd &
fi
if [ "$part" != table ]; then
  LFND_GPU_SHARE=$two_shares LFND_SEEDS=3 bash "$cells" "$T" "$out/trpo" walker2d:trpo:rl,lfnd hopper:trpo:rl,lfnd &
fi
wait_all
exit $FAILED
