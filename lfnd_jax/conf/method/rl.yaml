# Plain RL with the base algorithm: no demonstrations.
name: rl
