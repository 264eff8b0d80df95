# POfD (Kang et al. 2018): a discriminator D(s, a) = P(pair came from the agent), trained each
# iteration for d_steps Adam steps (binary cross-entropy) on the rollout's (s, tanh u) pairs,
# cut into d_steps minibatches, against as many demo instances drawn at random; then PPO/TRPO on
# r' = r - pofd_lambda * log D(s, a) (times env.reward_scaling, as the env reward is).
# Defaults follow the POfD reimplementation on OpenAI baselines' GAIL (fiberleif/POfD):
# reward_coeff 0.1, d_step 5, d_stepsize 3e-4, adversary_hidden_size 100 (two layers, tanh).
name: pofd
pofd_lambda: 0.1
d_steps: 5
d_learning_rate: 3e-4
d_hidden_sizes: [100, 100]
