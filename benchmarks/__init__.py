"""Benchmark scripts (not tests): ``python -m benchmarks.speed --help``."""
