# A whole run in about a minute on a 2-core CPU (tests use it).
name: tiny
num_envs: 16
batch_size: 16
num_minibatches: 4
num_evals: 4
num_eval_envs: 8
num_timesteps: 2e4
policy_hidden_sizes: [32, 32]
value_hidden_sizes: [32, 32]
