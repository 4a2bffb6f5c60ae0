"""Benchmarks for roloma (run as `python -m bench.<name>`)."""
