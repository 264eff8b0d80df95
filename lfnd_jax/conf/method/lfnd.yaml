# LfND (the paper's method): loss = l_d + lam * l_e with per-instance weights (Eqs. 1, 5-7).
name: lfnd
weighting: linear      # one_zero | linear | log
delta: 10.0            # linear form: w = max((Q - V) / delta, 0)
unit_mean_weights: false  # true: train on w / mean(w) over the set, the same ranking at LfND-noW's scale (beyond the paper)
lam: 1.0
bootstrap_truncated: false  # true: Q of a demo cut by the time limit goes on with V (beyond the paper)
normalize_with_demos: false  # true: observation statistics start from the demo states (beyond the paper)
demo_batch_size: 1024
demo_fits_scale: true  # false: the demo NLL trains the policy mean only, its scale is left to the RL term (beyond the paper)
