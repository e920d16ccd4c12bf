"""Benchmarks: the code behind `manipctl bench ...` (JSON-able results, the same code users run)."""
