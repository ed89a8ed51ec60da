"""Benchmark scripts; their figures are recorded in bench/results/."""
