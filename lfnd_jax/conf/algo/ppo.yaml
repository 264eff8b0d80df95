# PPO (the paper's Eq. 4 with epsilon = 0.2).
name: ppo
clip_eps: 0.2
gae_lambda: 0.95
value_cost: 0.5
normalize_advantage: true
max_grad_norm: null
