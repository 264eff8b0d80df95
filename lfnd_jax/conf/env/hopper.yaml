# Per-env PPO hyperparameters. Brax's notebook trains hopper with SAC only; these follow its PPO
# settings for halfcheetah/humanoid, except discounting: at 0.99 PPO learns to dive forward and
# fall (eval 572, 182 steps, after 52M steps); at 0.997 it hops the full episode (eval 2795).
# See lfnd_jax/data/DEMOS.md.
name: hopper
backend: mjx
episode_length: 1000
action_repeat: 1
num_timesteps: 5e7
reward_scaling: 1.0
discounting: 0.997
learning_rate: 3e-4
entropy_cost: 1e-3
unroll_length: 20
num_updates_per_batch: 8
