"""Benchmark sweeps: sweep files, one run per worker, resumable results, reports."""
