# LfND-noW: LfND with every demo instance weighted 1 (the paper's ablation).
name: lfnd_now
weighting: uniform
lam: 1.0
bootstrap_truncated: false  # true: Q of a demo cut by the time limit goes on with V (beyond the paper)
normalize_with_demos: false  # true: observation statistics start from the demo states (beyond the paper)
demo_batch_size: 1024
demo_fits_scale: true  # false: the demo NLL trains the policy mean only, its scale is left to the RL term (beyond the paper)
