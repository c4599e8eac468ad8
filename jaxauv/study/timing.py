"""Timing jitted work as the benchmarks do: each call ended by ``jax.block_until_ready`` (JAX
dispatches asynchronously), the median of several calls, compile timed apart by the caller."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any


def seconds(fn: Callable, *args: Any) -> tuple[Any, float]:
    """``fn(*args)``, waited for until every output is ready, and its wall time in s."""
    import jax

    start = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    return out, time.perf_counter() - start


def median_seconds(fn: Callable, *args: Any, repeats: int) -> float:
    """Median wall time in s of ``repeats`` calls ``fn(*args)`` (warm it up first)."""
    return statistics.median(seconds(fn, *args)[1] for _ in range(repeats))


def chained_median_seconds(fn: Callable, state: Any, *args: Any, repeats: int
                           ) -> tuple[float, Any]:
    """Median wall time in s of ``repeats`` steps ``state = fn(state, *args)`` (for a ``fn``
    that donates its state, as a loop of steps runs it), and the last state."""
    times = []
    for _ in range(repeats):
        state, elapsed = seconds(fn, state, *args)
        times.append(elapsed)
    return statistics.median(times), state
