env:
  name: halfcheetah
  backend: mjx
  episode_length: 1000
  action_repeat: 1
  num_timesteps: 50000000.0
  reward_scaling: 1.0
  discounting: 0.95
  learning_rate: 0.0003
  entropy_cost: 0.001
  unroll_length: 20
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
method:
  name: rl
  weighting: linear
  delta: 10.0
  lam: 1.0
  demo_batch_size: 1024
size:
  name: gpu
  num_envs: 16384
  batch_size: 1024
  num_minibatches: 32
  num_evals: 20
  num_eval_envs: 128
  num_timesteps: null
  episode_length: null
  unroll_length: null
  policy_hidden_sizes:
  - 32
  - 32
  - 32
  - 32
  value_hidden_sizes:
  - 256
  - 256
  - 256
  - 256
  - 256
seed: 0
num_timesteps: null
demos: null
run_dir: null
