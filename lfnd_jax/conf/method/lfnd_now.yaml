# LfND-noW: LfND with every demo instance weighted 1 (the paper's ablation).
name: lfnd_now
weighting: uniform
lam: 1.0
demo_batch_size: 1024
