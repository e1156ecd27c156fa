"""Numerics reports: accuracy against run time, the stiff cases, the benchmarks."""
