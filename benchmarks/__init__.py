"""Benchmarks, run on purpose (not by the tests): ``python -m benchmarks [--quick]``."""
