# Top-level config: `python -m lfnd_jax.train [group=choice ...] [key=value ...]`.
defaults:
  - config_schema
  - env: walker2d
  - algo: ppo
  - method: lfnd
  - size: auto
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

seed: 0
num_timesteps: null   # null: the size preset's budget, else the env's
demos: null           # a shipped set's name or a .npz path; null: the env's shipped set
run_dir: null         # null: Hydra's run directory below
checkpoint_every: 1   # save the whole train state every N evaluation chunks (RUN_DIR/checkpoints); 0: never
keep_checkpoints: 2   # keep the latest N checkpoints
num_devices: null     # devices to shard the env batch over; null: all of them if they divide size.num_envs, else 1
distributed: false    # one process per host (README, "Several devices"): all hosts' devices form one mesh

hydra:
  run:
    dir: runs/${env.name}_${method.name}_${algo.name}_seed${seed}_${now:%Y%m%d-%H%M%S}
  sweep:
    dir: runs/multirun_${now:%Y%m%d-%H%M%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
