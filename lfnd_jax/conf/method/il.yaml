# IL (the paper's "Imitation Learning only"): behaviour cloning, the unweighted demo NLL
# mean(-log pi(a*|s)) over all demo instances; no environment reward, no rollout. Evaluated in
# the env on the same schedule. An iteration is as many Adam steps (step size env.learning_rate,
# demo_batch_size instances each) as the base algorithm takes per iteration:
# algo=ppo: env.num_updates_per_batch x size.num_minibatches; algo=trpo: algo.value_epochs x
# size.num_minibatches (the Adam steps of TRPO's iteration). Observations are normalised with
# the demo states' statistics, fixed.
name: il
demo_batch_size: 1024
demo_fits_scale: true  # false: the demo NLL trains the policy mean only, not its scale (beyond the paper)
