# Shared by the scripts that run several processes side by side on one accelerator
# (acceptance_runs.sh, make_demo_sets.sh, parallel_runs.sh); source it, do not run it.

# split_args WORD... [-- REST...]: ITEMS gets the words before `--`, REST those after it.
split_args() {
  ITEMS=()
  while [ $# -gt 0 ] && [ "$1" != "--" ]; do ITEMS+=("$1"); shift; done
  [ "${1:-}" = "--" ] && shift
  REST=("$@")
}

# memory_share N: each of N processes' fraction of the accelerator's memory, LFND_GPU_SHARE
# (default 0.9) in all.
memory_share() {
  python3 -c "print(round(${LFND_GPU_SHARE:-0.9} / $1, 3))"
}

# wait_all: wait for every background job; FAILED gets how many exited non-zero.
wait_all() {
  FAILED=0
  for job in $(jobs -p); do wait "$job" || FAILED=$((FAILED + 1)); done
}
