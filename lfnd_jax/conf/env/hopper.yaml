# Per-env PPO hyperparameters. Brax's notebook trains hopper with SAC only; these follow its PPO settings for halfcheetah/humanoid.
name: hopper
backend: mjx
episode_length: 1000
action_repeat: 1
num_timesteps: 5e7
reward_scaling: 1.0
discounting: 0.99
learning_rate: 3e-4
entropy_cost: 1e-3
unroll_length: 20
num_updates_per_batch: 8
