# A pure-JAX cart-pole for CPU smoke tests (lfnd_jax/cartpole.py), not one of the paper's envs:
# inverted_pendulum's interface and PPO hyperparameters, no brax backend.
name: cartpole
backend: jax
episode_length: 1000
action_repeat: 1
num_timesteps: 2e6
reward_scaling: 10.0
discounting: 0.97
learning_rate: 3e-4
entropy_cost: 1e-2
unroll_length: 5
num_updates_per_batch: 4
