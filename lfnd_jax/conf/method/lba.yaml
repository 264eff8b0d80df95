# LbA (the paper's "Learning policy by AlphaGo"): pretrain_steps Adam steps of behaviour cloning
# (unweighted demo NLL, demo_batch_size instances each, step size env.learning_rate) inside
# init, then plain PPO/TRPO from those parameters. The observation statistics are the demo
# states', as in pre-training.
# pretrain_steps: baselines' GAIL/POfD behaviour cloning (BC_max_iter = 1e4).
# freeze_statistics: true keeps those statistics for the whole run (IL's), so that RL starts from
# and goes on with the policy pre-training made; false folds every rollout into them, as the other
# methods do, which moves the pre-trained policy's inputs: on inverted_pendulum its eval return
# fell from 338-508 to 10-31 within 24 TRPO iterations, with the parameters read through the
# pre-training statistics still at 222-334 (experiments/results/table_inverted_pendulum_trpo_cpu_20261217).
name: lba
pretrain_steps: 10000
demo_batch_size: 1024
freeze_statistics: true
demo_fits_scale: true  # false: the demo NLL trains the policy mean only, its scale is left to the RL term (beyond the paper)
