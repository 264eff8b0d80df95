# Full scale on one accelerator: brax's PPO settings (2048 envs, batch 1024, 32 minibatches).
name: gpu
num_envs: 2048
batch_size: 1024
num_minibatches: 32
num_evals: 20
num_eval_envs: 128
num_timesteps: null
policy_hidden_sizes: [32, 32, 32, 32]
value_hidden_sizes: [256, 256, 256, 256, 256]
