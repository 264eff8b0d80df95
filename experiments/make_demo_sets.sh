#!/usr/bin/env bash
# Train expert + immature policies and generate the default demo set (10 trajectories, noise
# ratio 0.5, seed 0) for each named env, all envs at once on one accelerator (each process gets
# an equal share of its memory, of LFND_GPU_SHARE in all, default 0.9; their GPU work interleaves).
# Usage: experiments/make_demo_sets.sh OUT_DIR ENV [ENV ...] [-- TRAINER_OVERRIDE ...]
# An override written ENV:KEY=VALUE applies to that env only (e.g. hopper:env.discounting=0.997).
# Writes OUT_DIR/ENV/{expert,immature}.msgpack, run/ (summary.json, learning_curve.png),
# demos.npz and log.txt. Exit status: the number of envs that failed.
set -u
. "$(dirname "$0")/launch.sh"
out=$1; shift
split_args "$@"
envs=("${ITEMS[@]}")
share=$(memory_share ${#envs[@]})
for env in "${envs[@]}"; do
  (
    d=$out/$env
    mkdir -p "$d"
    overrides=()
    for o in "${REST[@]}"; do
      case "$o" in
        "$env":*) overrides+=("${o#"$env":}") ;;
        *:*) ;;
        *) overrides+=("$o") ;;
      esac
    done
    export XLA_PYTHON_CLIENT_MEM_FRACTION=$share PYTHONUNBUFFERED=1
    python3 -m lfnd_jax.demos.train_experts env="$env" "${overrides[@]}" out="$d" >"$d/log.txt" 2>&1 &&
      python3 -m lfnd_jax.demos env="$env" seed=0 out="$d/demos.npz" \
        expert="$d/expert.msgpack" immature="$d/immature.msgpack" >>"$d/log.txt" 2>&1
    status=$?
    echo "$env: exit $status"
    exit $status
  ) &
done
wait_all
exit $FAILED
