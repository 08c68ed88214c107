"""Benchmarks: each prints a table and a final summary line; run all with ``python -m benchmarks``."""
