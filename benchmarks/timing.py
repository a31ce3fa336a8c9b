"""Wall-clock times of repeated calls, shared by the benchmark scripts.

The scripts run as ``python benchmarks/NAME.py``, so this folder is first on
``sys.path`` and they import it as ``timing``.
"""

from __future__ import annotations

import time

import numpy as np


def call_seconds(fn, repeat: int, warmup: int = 0):
    """Seconds taken by each of ``repeat`` calls of ``fn()``, after ``warmup`` calls left untimed.

    Returns
    -------
    seconds : (repeat,) ndarray
    last : object
        What the last call returned.
    """
    for _ in range(warmup):
        fn()
    seconds, last = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        last = fn()
        seconds.append(time.perf_counter() - t)
    return np.array(seconds), last


def best_ms(fn, repeat: int) -> float:
    """Milliseconds of the fastest of ``repeat`` calls."""
    return 1e3 * float(call_seconds(fn, repeat)[0].min())


def median_ms(fn, repeat: int, warmup: int = 0) -> float:
    """Median milliseconds of ``repeat`` calls (after ``warmup`` untimed ones)."""
    return 1e3 * float(np.median(call_seconds(fn, repeat, warmup)[0]))
