# LbA (the paper's "Learning policy by AlphaGo"): pretrain_steps Adam steps of behaviour cloning
# (unweighted demo NLL, demo_batch_size instances each, step size env.learning_rate) inside
# init, then plain PPO/TRPO from those parameters. The observation statistics start as the demo
# states' and keep running over the rollouts.
# pretrain_steps: baselines' GAIL/POfD behaviour cloning (BC_max_iter = 1e4).
name: lba
pretrain_steps: 10000
demo_batch_size: 1024
