"""Benchmarks of the hot paths (``sgbench bench ...``), each against a bare baseline
measured in the same run, so that the ratio survives a noisy machine."""

import time


def timed(fn, bucket: str, totals: dict):
    """``fn`` wrapped to add its wall time (seconds) to ``totals[bucket]`` on every call."""
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            totals[bucket] += time.perf_counter() - t0
    return wrapper
