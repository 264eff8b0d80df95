"""Base algorithms: one policy/value update each, as pure functions."""
