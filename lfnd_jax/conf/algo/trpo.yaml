# TRPO (the paper's Eq. 3, beta = 0.01): natural-gradient steps on the method's objective inside
# a mean-KL trust region; the critic trains apart with Adam, value_epochs x size.num_minibatches.
#
# | key                 | ours | paper | where ours comes from                                        |
# |---------------------|------|-------|--------------------------------------------------------------|
# | max_kl (beta)       | 0.01 | 0.01  | the paper (also Schulman et al. 2015, baselines' mujoco)     |
# | cg_iters            | 10   | -     | Schulman et al. 2015; OpenAI baselines trpo_mpi mujoco       |
# | cg_damping          | 0.1  | -     | OpenAI baselines trpo_mpi mujoco                             |
# | max_backtracks      | 10   | -     | OpenAI baselines (10 tries)                                  |
# | backtrack_coef      | 0.5  | -     | OpenAI baselines (the step halves each try)                  |
# | value_learning_rate | 1e-3 | -     | baselines' mujoco vf_stepsize, Spinning Up's vf_lr           |
# | value_epochs        | 10   | -     | ours; baselines fits 5 epochs x 16 minibatches (80 steps), Spinning Up 80 steps |
# | gae_lambda          | 0.95 | -     | ours: as our PPO (baselines' mujoco TRPO: 0.98)              |
# | kl_on_demos         | true | -     | ours: the paper's Eq. 3 constrains the agent's states only (false) |
# Ours, not baselines': a step is accepted only if KL <= max_kl (baselines allows 1.5 * max_kl)
# and the objective strictly improves; with no such step the policy is left unchanged.
# kl_on_demos (lfnd, lfnd_now): constrain mean KL on the agent's states + mean KL on the demo
# states, so the demo loss's natural step is bounded by the trust region, not by the damping alone
# (see lfnd_jax/algos/trpo.py). Measured on inverted_pendulum (size=tiny, 6 seeds, 4e4 steps):
# false: the line search cuts most steps by 2^5-2^8 and 1 of 6 seeds never learns; true: full
# steps are accepted and all 6 balance the pole (1000).
# At size=cpu (3 seeds, 3e5 steps, default demo_fits_scale) false lowered LfND's and LfND-noW's
# curve means by 29-230 (experiments/results/demo_fits_scale_inverted_pendulum_cpu_20261218/).
name: trpo
gae_lambda: 0.95
normalize_advantage: true
max_grad_norm: null   # clips the critic's gradients only
max_kl: 0.01
cg_iters: 10
cg_damping: 0.1
max_backtracks: 10
backtrack_coef: 0.5
kl_on_demos: true
value_learning_rate: 1e-3
value_epochs: 10
