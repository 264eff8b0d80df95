"""The tests' common trainer overrides, apart from conftest so that subprocess scripts can take
them without conftest's jax work at import (a `distributed=true` process must not touch jax
before it connects)."""

# The pure-JAX cartpole (brax inverted_pendulum's interface) traces and compiles a training
# program ~3x faster than brax's pendulum on its `generalized` backend on a 2-core CPU.
PENDULUM = ["env=cartpole", "size=tiny"]
# For runs of the default method (lfnd) without a set of their own: the cartpole ships none, and
# the shipped inverted_pendulum set has its sizes (obs 4, action 1, 1000 steps).
SHIPPED_DEMOS = "demos=inverted_pendulum"
