# Per-env PPO hyperparameters. From brax's PPO training notebook.
name: humanoid
backend: mjx
episode_length: 1000
action_repeat: 1
num_timesteps: 5e7
reward_scaling: 0.1
discounting: 0.97
learning_rate: 3e-4
entropy_cost: 1e-3
unroll_length: 10
num_updates_per_batch: 8
