"""`python -m experiments.sweep study=table env=walker2d algo=ppo seeds=5 out=DIR [-- TRAINER_OVERRIDES]`.

Runs the variants of one study on one (env, algo): each variant is all its seeds `vmap`-ed in
one program (`experiments.programs.Program`: init, a chunk of `iters_per_eval` iterations
looped on the host, and one evaluation of every chunk's policy at the end; on the CPU a
`lax.map`, one seed after another: `programs.batched`; seed s is `python -m lfnd_jax.train
seed=s` up to float rounding, which training amplifies), and writes
`DIR/<env>_<algo>[_nr<ratio>]/<variant>.json` (eval-return curves per seed, per-evaluation
means of the demo-weight metrics, timings and SPS, device, git revision, the overrides). A
variant whose file exists (and was not stopped early) is skipped, so a study can be run in
pieces that fit a time limit and resumed (a file of another run, with other trainer overrides or
seed count, is an error naming it, not skipped). `experiments.programs.sweep_groups` is the same on
several demo sets (`experiments.noise_ratio`'s ratios): the demo instances are a run-time
argument of the trainer, so each variant trains every set it has not done yet, times every
seed, in one program (`vmap(vmap(...))` over sets x seeds).

Options (key=value): `study` (table | weighting; which variants), `variants` (comma list to run
a subset, default all of the study's), `env`, `algo`, `seeds` (count, seeds 0..n-1), `out`,
`noise_ratio` (none: the env's shipped set; else a set regenerated from the shipped expert and
immature policies with `demo_seed`, saved beside the results), `policies` (a directory with the
`expert.msgpack` and `immature.msgpack` to regenerate from instead of the shipped ones, e.g.
`lfnd_jax.demos.train_experts`' out), `compile_workers` (how many functions compile at once, default
2: the programs' functions compile in the background in the order they are needed, and each
program trains as soon as its `init` and `chunk` have compiled, its evaluation and the later
programs compiling beside it), `train_while_compiling` (none, the default: so on a GPU, while on
the CPU, whose cores the compiles use, every function compiles before the first program trains;
1 or 0 to choose), `merge_weightings` (1, the
default: variants that differ only in their weighting — LfND's forms and deltas, LfND-noW —
train in one program, their weightings `vmap`-ed as data like the sets: on a GPU an MJX step
takes about as long for a few envs as for thousands, so they should cost little more than one
variant (not yet timed on a GPU); 0: one program per variant), `time_budget_s` (each program's
training seconds, compile and evaluation excluded: no chunk of `iters_per_eval` iterations
starts that would end past it by the slowest chunk so far, so a sweep ends inside a time limit such as a device command's; the curve so
far is evaluated and written with `stopped_early`, the report marks it with †, and a rerun
continues it from the states it stopped with, saved beside its results in `.partial/`
(`experiments.partial`: same curves as a run through), `deadline_s` (the sweep's wall seconds
from its start, compile included: the programs run one after another (IL's first: it trains in
seconds), each with what is left of it after a reserve for its evaluation (with `time_budget_s`
too, the smaller of the two): `eval_reserve_s`, default 60, for the first program, then twice the
slowest evaluation measured so far (by this sweep, or, on the same kind of device, by the stopped
programs it continues, so that a rerun keeps back what their evaluation took), scaled to the
program's runs, plus 10 s (`programs.eval_reserve`); once less than twice the reserve is left the rest are not started,
but for a continued program whose remaining chunks fit (1.5 times its seconds per chunk so far:
`partial.rest_seconds`), and a rerun trains them; so a command's time goes to finishing
programs, not to stopping all of them early), `evaluate_stopped` (1, the default; 0 for a
command that another with the same `out` continues: a program the deadline stops is saved and
neither evaluated nor written, so each trains until `eval_reserve_s`, as configured and meant
only for writing its states, before the deadline, instead of evaluating snapshots that the next
command evaluates again; a finished program is saved before its evaluation too, which the
command may not outlast). Each program prints a line per evaluation (env
steps, SPS over its runs, the training return). Everything after `--` goes to the trainer's
config (`size=gpu`, `num_timesteps=5e6`, ...). Every option, the trainer's too, is checked
(`experiments.options`) before the training code and jax are imported, so a typo is reported in
about half a second. `python -m experiments.report DIR` turns the files into the paper's tables
and figures.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Optional

from experiments.options import SweepConfig, parse, resolved_variants, run_cli, selected


def sweep(cfg: SweepConfig, trainer_overrides: list[str], log=print) -> Path:
    """Run every selected variant not done yet on `cfg.noise_ratio`'s set; return the group directory."""
    started = time.time()  # deadline_s counts from here, before jax's import and the compiles
    variants = resolved_variants(cfg.env, cfg.algo, trainer_overrides, selected(cfg))
    from experiments.programs import sweep_groups  # jax's import takes seconds: only once every option is checked

    return sweep_groups(cfg, [cfg.noise_ratio], variants, log, started)[0]


def main(argv: Optional[list] = None) -> int:
    return run_cli(lambda: sweep(*parse(list(sys.argv[1:] if argv is None else argv))))


if __name__ == "__main__":
    sys.exit(main())
