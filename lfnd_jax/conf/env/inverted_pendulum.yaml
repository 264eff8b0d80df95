# Per-env PPO hyperparameters. From brax's PPO training notebook.
name: inverted_pendulum
backend: mjx
episode_length: 1000
action_repeat: 1
num_timesteps: 2e6
reward_scaling: 10.0
discounting: 0.97
learning_rate: 3e-4
entropy_cost: 1e-2
unroll_length: 5
num_updates_per_batch: 4
