#!/usr/bin/env bash
# Table-study sweeps side by side on one accelerator, one process per CELL, all stopped within
# SECONDS so that one device command (10 minutes at most) holds them: the GPU sizes of issue 8's
# table at a stated budget (LFND_SEEDS seeds `vmap`-ed, default 3; num_timesteps=2e6, 20
# evaluations of 64 envs; PPO at 1,024 envs and batch 128, TRPO at 512 and 64; 8 minibatches),
# each process with LFND_GPU_SHARE (default 0.9) / (number of CELLs) of the memory.
#   CELL = ENV:ALGO:VARIANTS, e.g. hopper:trpo:il,lba (VARIANTS: the table's rl, lfnd_now, il,
#   lba, pofd, lfnd; a process trains its variants' programs in turn).
# Writes OUT/<env>_<algo>/<variant>.json and OUT/sweep_<env>_<algo>_<variants>.log. Each sweep
# runs with deadline_s = SECONDS - 25 and eval_reserve_s = 30 s per CELL, at least 70 (the
# processes share the card: on an H100 on 2026-12-21 an evaluation took 13-44 s beside one other
# process, 48-72 s beside three, and one more than 80 s): its programs run in turn, each with
# what is left after that reserve for its evaluation (for the process's first program; the later
# ones keep twice its measured evaluation + 10 s, experiments.programs.eval_reserve), so a program
# writes its curve (marked stopped_early if the deadline ended it) before the process is killed,
# and once less than twice the reserve is left the rest are not started. The sweeps skip variants whose JSON is complete
# in OUT and continue a program stopped early from its states in OUT/<env>_<algo>/.partial
# (experiments.partial), so a second command with the same OUT (on the same machine, or a copy
# of the first's files) finishes what the first could not. The .partial folders hold every env's
# state (tens of MB at these sizes): leave them out of what comes back
# (`tar --exclude=.partial`).
# Overrides after `--` go to every cell's trainer (after the sizes above, so they win).
# Usage: experiments/table_cells.sh SECONDS OUT CELL [CELL ...] [-- TRAINER_OVERRIDES]
set -u
. "$(dirname "$0")/launch.sh"
usage="usage: $0 SECONDS OUT ENV:ALGO:VARIANTS [ENV:ALGO:VARIANTS ...] [-- TRAINER_OVERRIDES]"
[ $# -ge 3 ] || { echo "$usage" >&2; exit 2; }
T=$1 out=$2
shift 2
split_args "$@"
cells=("${ITEMS[@]}")
case "$T" in
  '' | *[!0-9]*) echo "$0: SECONDS must be a whole number of seconds, got '$T'; $usage" >&2; exit 2 ;;
esac
[ "$T" -ge 300 ] || { echo "$0: SECONDS must be at least 300, got $T; $usage" >&2; exit 2; }
[ ${#cells[@]} -ge 1 ] || { echo "$usage" >&2; exit 2; }
shipped="$(dirname "$0")/../lfnd_jax/data/demos"  # a table sweep trains on the env's shipped set
methods=" rl lfnd_now il lba pofd lfnd "  # experiments/options.py's STUDIES["table"] (a test checks they agree)
for cell in "${cells[@]}"; do
  IFS=: read -r env algo variants extra <<<"$cell"
  [ -n "$variants" ] && [ -z "$extra" ] || { echo "$0: cell '$cell' is not ENV:ALGO:VARIANTS; $usage" >&2; exit 2; }
  [ -n "$env" ] && [ -f "$shipped/$env.npz" ] || {
    echo "$0: cell '$cell': unknown env '$env' (one with a shipped set in $shipped: $(cd "$shipped" && ls *.npz | sed 's/\.npz$//' | paste -sd ' ' -))" >&2
    exit 2
  }
  case "$algo" in ppo | trpo) ;; *) echo "$0: cell '$cell': unknown algo '$algo' (ppo or trpo)" >&2; exit 2 ;; esac
  for v in ${variants//,/ }; do
    [[ $methods == *" $v "* ]] || { echo "$0: cell '$cell': unknown variant '$v' (of:$methods)" >&2; exit 2; }
  done
done
share=$(memory_share ${#cells[@]})
reserve=$((30 * ${#cells[@]}))
[ "$reserve" -ge 70 ] || reserve=70
mkdir -p "$out"
export XLA_PYTHON_CLIENT_MEM_FRACTION=$share PYTHONUNBUFFERED=1
for cell in "${cells[@]}"; do
  IFS=: read -r env algo variants <<<"$cell"
  case "$algo" in ppo) per_algo=(size.num_envs=1024 size.batch_size=128) ;; trpo) per_algo=(size.num_envs=512 size.batch_size=64) ;; esac
  timeout $((T - 15)) python3 -m experiments.sweep study=table variants=$variants env=$env algo=$algo seeds=${LFND_SEEDS:-3} out="$out" \
    deadline_s=$((T - 25)) eval_reserve_s=$reserve -- size=gpu size.num_minibatches=8 num_timesteps=2e6 size.num_evals=20 \
    size.num_eval_envs=64 "${per_algo[@]}" "${REST[@]}" >>"$out/sweep_${env}_${algo}_${variants//,/_}.log" 2>&1 &
done
wait_all
exit $FAILED
