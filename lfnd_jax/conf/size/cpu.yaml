# The laptop default: minutes on a few CPU cores.
name: cpu
num_envs: 32
batch_size: 32
num_minibatches: 8
num_evals: 10
num_eval_envs: 16
num_timesteps: 2e5
policy_hidden_sizes: [32, 32]
value_hidden_sizes: [64, 64]
