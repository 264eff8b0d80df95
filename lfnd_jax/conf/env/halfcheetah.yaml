# Per-env PPO hyperparameters. From brax's PPO training notebook.
name: halfcheetah
backend: mjx
episode_length: 1000
action_repeat: 1
num_timesteps: 5e7
reward_scaling: 1.0
discounting: 0.95
learning_rate: 3e-4
entropy_cost: 1e-3
unroll_length: 20
num_updates_per_batch: 8
