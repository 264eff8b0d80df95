env:
  name: humanoidstandup
  backend: mjx
  episode_length: 1000
  action_repeat: 1
  num_timesteps: 100000000.0
  reward_scaling: 0.1
  discounting: 0.97
  learning_rate: 0.0006
  entropy_cost: 0.01
  unroll_length: 15
  num_updates_per_batch: 8
algo:
  name: ppo
  clip_eps: 0.2
  gae_lambda: 0.95
  value_cost: 0.5
  normalize_advantage: true
  max_grad_norm: null
  max_kl: 0.01
  cg_iters: 10
  cg_damping: 0.1
  max_backtracks: 10
  backtrack_coef: 0.5
  kl_on_demos: true
  value_learning_rate: 0.001
  value_epochs: 10
  policy_scale: state
method:
  name: rl
  weighting: linear
  delta: 10.0
  unit_mean_weights: false
  lam: 1.0
  bootstrap_truncated: false
  normalize_with_demos: false
  demo_batch_size: 1024
  demo_fits_scale: true
  pretrain_steps: 10000
  freeze_statistics: true
  pofd_lambda: 0.1
  d_steps: 5
  d_learning_rate: 0.0003
  d_hidden_sizes:
  - 100
  - 100
size:
  name: cpu
  num_envs: 32
  batch_size: 32
  num_minibatches: 8
  num_evals: 20
  num_eval_envs: 16
  num_timesteps: 200000.0
  episode_length: null
  unroll_length: null
  policy_hidden_sizes:
  - 32
  - 32
  value_hidden_sizes:
  - 64
  - 64
seed: 0
num_timesteps: 3000000.0
demos: null
run_dir: null
checkpoint_every: 1
keep_checkpoints: 2
num_devices: null
distributed: false
