#!/usr/bin/env bash
# Several `python -m lfnd_jax.train` runs at once on one accelerator (each process gets an equal
# share of its memory, of LFND_GPU_SHARE in all, default 0.9; their GPU work interleaves), then
# one results table of them all.
# Usage: experiments/parallel_runs.sh OUT_DIR NAME:"OVERRIDES" [NAME:"OVERRIDES" ...] [-- COMMON ...]
#   e.g. experiments/parallel_runs.sh out trpo:"algo=trpo method=rl" lfnd_trpo:"algo=trpo" -- env=walker2d size=gpu
# Writes OUT_DIR/NAME/ (the run directory, log.txt) and OUT_DIR/results.{json,md}
# (experiments/summarize.py). Exit status: the number of runs that failed.
set -u
. "$(dirname "$0")/launch.sh"
out=$1; shift
split_args "$@"
runs=("${ITEMS[@]}")
share=$(memory_share ${#runs[@]})
mkdir -p "$out"
for spec in "${runs[@]}"; do
  name=${spec%%:*}
  read -r -a own <<<"${spec#*:}"
  (
    mkdir -p "$out/$name"
    export XLA_PYTHON_CLIENT_MEM_FRACTION=$share PYTHONUNBUFFERED=1
    python3 -m lfnd_jax.train "${REST[@]}" "${own[@]}" run_dir="$out/$name" >"$out/$name/log.txt" 2>&1
    status=$?
    echo "$name: exit $status"
    exit $status
  ) &
done
wait_all
python3 -m experiments.summarize "$out" || FAILED=$((FAILED + 1))
exit $FAILED
