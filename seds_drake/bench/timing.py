"""Shared timing helper of the benchmarks."""

from __future__ import annotations

import time

import numpy as np


def median_call_us(fn, calls: int, repeats: int, warmup: int = 0) -> float:
    """Median over ``repeats`` blocks of the time per call of ``fn(i)``, i = 0..calls-1, in us.

    ``warmup`` calls (at most ``calls``) run first and are not timed.
    """
    for i in range(min(calls, warmup)):
        fn(i)
    blocks = []
    for _ in range(repeats):
        start = time.perf_counter()
        for i in range(calls):
            fn(i)
        blocks.append((time.perf_counter() - start) / calls)
    return float(np.median(blocks) * 1e6)
