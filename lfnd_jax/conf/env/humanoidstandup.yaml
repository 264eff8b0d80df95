# Per-env PPO hyperparameters. From brax's PPO training notebook.
name: humanoidstandup
backend: mjx
episode_length: 1000
action_repeat: 1
num_timesteps: 1e8
reward_scaling: 0.1
discounting: 0.97
learning_rate: 6e-4
entropy_cost: 1e-2
unroll_length: 15
num_updates_per_batch: 8
