"""Benchmarks (run as modules, e.g. `python -m benchmarks.brax_ppo`)."""
