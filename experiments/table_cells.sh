#!/usr/bin/env bash
# Table-study sweeps side by side on one accelerator, one process per CELL, all stopped within
# SECONDS so that one device command (10 minutes at most) holds them: the GPU sizes of issue 8's
# table at a stated budget (LFND_SEEDS seeds `vmap`-ed, default 3; num_timesteps=2e6, 20
# evaluations of 64 envs; PPO at 1,024 envs and batch 128, TRPO at 512 and 64; 8 minibatches),
# each process with LFND_GPU_SHARE (default 0.9) / (number of CELLs) of the memory. The three
# studies run at the same sizes as cells with a STUDY/ prefix:
#   ENV:ALGO:VARIANTS, e.g. hopper:trpo:il,lba: the table (VARIANTS: rl, lfnd_now, il, lba,
#     pofd, lfnd; a process trains its variants' programs in turn), written to OUT/<env>_<algo>/;
#   weighting/ENV:ALGO:VARIANTS (rl, one_zero, linear10, linear20, log): OUT/weighting/<env>_<algo>/;
#   noise_ratio/ENV:ALGO:VARIANTS:RATIOS, e.g. noise_ratio/walker2d:trpo:rl,lfnd:0,0.5,1 (the
#     table's variants; ratios in [0, 1]): OUT/noise_ratio/<env>_<algo>_nr<ratio>/, a variant's
#     ratios in one program; the comparison with LfND reads every variant's files there, so cells
#     may split the variants (noise_ratio/walker2d:trpo:lfnd:0,0.5,1 beside ...:pofd:0,0.5,1);
#   noise_identification/ENV:ALGO: OUT/noise_identification/<env>_<algo>/ (it has no deadline:
#     a command that ends while its IL trains keeps LfND's weights for the next).
# Each process logs to OUT/<sweep|study>_<env>_<algo>[_<variants>[_<ratios>]].log. Each sweep
# runs with deadline_s = SECONDS - 25 and eval_reserve_s = 30 s per CELL (60 for
# humanoidstandup's, below), at least 70 (the processes share the card: on an H100 on
# 2026-12-21 an evaluation took 13-44 s beside one other process, 48-72 s beside three, and one
# more than 80 s): its programs run in turn, each with what is left after that reserve for its
# evaluation (until an evaluation is measured: then twice the slowest measured + 10 s,
# experiments.programs.eval_reserve, those of the stopped programs it continues, from their
# JSONs in OUT of the same kind of card, included), so a program writes its curve (marked
# stopped_early if the deadline ended it) before the process is killed, and once less than twice
# the reserve is left the rest are not started. humanoidstandup's evaluations are slow (1,000
# steps of 64 envs per snapshot: 133-344 s beside six other processes on an H100 on 2026-12-22,
# against 7-36 s for humanoid's), so its cells get 60 s per CELL; run them three or four at a
# time, not seven. The sweeps skip variants whose JSON is complete in OUT and continue a program
# stopped early from its states in OUT/<env>_<algo>/.partial (experiments.partial), so a second
# command with the same OUT (on the same machine, or a copy of the first's files) finishes what
# the first could not. The .partial folders hold every env's state (tens of MB at these sizes):
# leave them out of what comes back (`tar --exclude=.partial`). With LFND_EVALUATE_STOPPED=0, for
# a command that another with the same OUT on the same machine continues, the sweeps get
# evaluate_stopped=0 and eval_reserve_s=45 (time to write the states): the programs the deadline
# stops are saved without an evaluation or a JSON, so they train until 45 s before it rather than
# evaluating snapshots that the next command evaluates again (humanoidstandup's cost 133-344 s).
# Two cells must not train the same variant into the same folder (e.g. the same ENV:ALGO variant
# twice, or noise_ratio cells sharing a ratio and a variant): they would race on its files.
# Overrides after `--` go to every cell's trainer (after the sizes above, so they win).
# Usage: experiments/table_cells.sh SECONDS OUT CELL [CELL ...] [-- TRAINER_OVERRIDES]
set -u
. "$(dirname "$0")/launch.sh"
usage="usage: $0 SECONDS OUT [STUDY/]ENV:ALGO:VARIANTS ... (noise_ratio/ENV:ALGO:VARIANTS:RATIOS, noise_identification/ENV:ALGO) [-- TRAINER_OVERRIDES]"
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
weightings=" rl one_zero linear10 linear20 log "  # and its STUDIES["weighting"]
# parse_cell CELL: STUDY ENV ALGO VARIANTS RATIOS of a cell (table: no prefix), or exit 2 naming what is wrong.
parse_cell() {
  local cell=$1 spec extra known v r
  STUDY=table spec=$cell
  [[ $cell == */* ]] && STUDY=${cell%%/*} spec=${cell#*/}
  IFS=: read -r ENV ALGO VARIANTS RATIOS extra <<<"$spec"
  case "$STUDY" in
    table) [ -n "$VARIANTS" ] && [ -z "$RATIOS$extra" ] || { echo "$0: cell '$cell' is not ENV:ALGO:VARIANTS; $usage" >&2; exit 2; } ;;
    weighting) [ -n "$VARIANTS" ] && [ -z "$RATIOS$extra" ] || { echo "$0: cell '$cell' is not weighting/ENV:ALGO:VARIANTS; $usage" >&2; exit 2; } ;;
    noise_ratio) [ -n "$VARIANTS" ] && [ -n "$RATIOS" ] && [ -z "$extra" ] || { echo "$0: cell '$cell' is not noise_ratio/ENV:ALGO:VARIANTS:RATIOS; $usage" >&2; exit 2; } ;;
    noise_identification) [ -z "$VARIANTS$RATIOS$extra" ] || { echo "$0: cell '$cell' is not noise_identification/ENV:ALGO; $usage" >&2; exit 2; } ;;
    *) echo "$0: cell '$cell': unknown study '$STUDY' (table, weighting, noise_ratio or noise_identification)" >&2; exit 2 ;;
  esac
  [ -n "$ENV" ] && [ -f "$shipped/$ENV.npz" ] || {
    echo "$0: cell '$cell': unknown env '$ENV' (one with a shipped set in $shipped: $(cd "$shipped" && ls *.npz | sed 's/\.npz$//' | paste -sd ' ' -))" >&2
    exit 2
  }
  case "$ALGO" in ppo | trpo) ;; *) echo "$0: cell '$cell': unknown algo '$ALGO' (ppo or trpo)" >&2; exit 2 ;; esac
  known=$methods
  [ "$STUDY" = weighting ] && known=$weightings
  for v in ${VARIANTS//,/ }; do
    [[ $known == *" $v "* ]] || { echo "$0: cell '$cell': unknown variant '$v' (of:$known)" >&2; exit 2; }
  done
  if [ "$STUDY" = noise_ratio ]; then
    for r in ${RATIOS//,/ }; do
      [[ $r =~ ^(0(\.[0-9]+)?|1(\.0+)?|\.[0-9]+)$ ]] || { echo "$0: cell '$cell': noise ratio '$r' is not a number in [0, 1]" >&2; exit 2; }
    done
  fi
}
for cell in "${cells[@]}"; do parse_cell "$cell"; done
share=$(memory_share ${#cells[@]})
mkdir -p "$out"
export XLA_PYTHON_CLIENT_MEM_FRACTION=$share PYTHONUNBUFFERED=1
for cell in "${cells[@]}"; do
  parse_cell "$cell"
  case "$ALGO" in ppo) per_algo=(size.num_envs=1024 size.batch_size=128) ;; trpo) per_algo=(size.num_envs=512 size.batch_size=64) ;; esac
  sizes=(size=gpu size.num_minibatches=8 num_timesteps=2e6 size.num_evals=20 size.num_eval_envs=64 "${per_algo[@]}" "${REST[@]}")
  common=(env=$ENV algo=$ALGO seeds=${LFND_SEEDS:-3})
  per_cell=30
  [ "$ENV" = humanoidstandup ] && per_cell=60  # its evaluations are slow (the header says why)
  reserve=$((per_cell * ${#cells[@]}))
  [ "$reserve" -ge 70 ] || reserve=70
  keep=()  # a command that another continues: the reserve need only cover writing the states
  [ "${LFND_EVALUATE_STOPPED:-1}" = 0 ] && reserve=45 keep=(evaluate_stopped=0)
  deadline=(deadline_s=$((T - 25)) eval_reserve_s=$reserve "${keep[@]}")
  case "$STUDY" in
    table) run=(experiments.sweep study=table variants=$VARIANTS "${common[@]}" out="$out" "${deadline[@]}") log=sweep_${ENV}_${ALGO}_${VARIANTS//,/_} ;;
    weighting) run=(experiments.sweep study=weighting variants=$VARIANTS "${common[@]}" out="$out/weighting" "${deadline[@]}") log=weighting_${ENV}_${ALGO}_${VARIANTS//,/_} ;;
    noise_ratio) run=(experiments.noise_ratio variants=$VARIANTS ratios=$RATIOS "${common[@]}" out="$out/noise_ratio" "${deadline[@]}") log=noise_ratio_${ENV}_${ALGO}_${VARIANTS//,/_}_${RATIOS//,/_} ;;
    noise_identification) run=(experiments.noise_identification "${common[@]}" out="$out/noise_identification") log=noise_identification_${ENV}_${ALGO} ;;
  esac
  timeout $((T - 15)) python3 -m "${run[@]}" -- "${sizes[@]}" >>"$out/$log.log" 2>&1 &
done
wait_all
exit $FAILED
