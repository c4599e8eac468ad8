"""Where compiled time goes: XLA's FLOP count of a function, a profiler trace of chained calls
summed by operation kind (matmuls, gathers and scatters, while-loops, copies, the rest), and this
machine's float32 matmul rate as the yardstick (``experiments/profile_train.py``)."""

from __future__ import annotations

import collections
import gzip
import json
import re
import tempfile
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp

from jaxauv.study.timing import median_seconds, seconds


def gflop(fn: Callable, *args) -> float:
    """XLA's cost analysis of ``fn(*args)`` compiled: floating-point operations, in G."""
    cost = jax.jit(fn).lower(*args).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost  # older jax: one dict per device
    return float(cost.get("flops", float("nan"))) / 1e9


#: an XLA:CPU operation's kind from its HLO name (e.g. ``dot.96``); ``ynn_fusion`` is a
#: matmul XLA hands to XNNPACK with the element-wise work fused into it
OP_KINDS = (("matmul", re.compile(r"^(dot|ynn_fusion|convolution)")),
            ("gather/scatter", re.compile(r"gather|scatter")),
            ("while-loop", re.compile(r"^while")),
            ("copy", re.compile(r"^(copy|transpose)")))


def op_kind(name: str) -> str | None:
    """The kind of a trace event that is one compiled operation, ``None`` for the runtime's and
    Python's own events (executor, thread pool, API calls)."""
    if name.startswith(("$", "ThunkExecutor", "SlinkyThreadPool", "PjitFunction")):
        return None
    return next((kind for kind, pattern in OP_KINDS if pattern.search(name)), "other")


def op_kind_ms(events: list[dict], calls: int) -> dict[str, float]:
    """Per-call time in ms of each operation kind in perfetto trace ``events`` of ``calls``
    calls. Operations on different threads overlap, so the kinds can sum to more than the
    call's wall time."""
    total: collections.Counter = collections.Counter()
    for event in events:
        kind = op_kind(event.get("name", "")) if event.get("ph") == "X" else None
        if kind is not None:
            total[kind] += event.get("dur", 0) / 1e3  # perfetto durations are in us
    return {kind: total[kind] / calls for kind in [k for k, _ in OP_KINDS] + ["other"]}


def traced_op_ms(fn: Callable, state, *args, calls: int = 3) -> tuple[dict[str, float], object]:
    """:func:`op_kind_ms` of ``calls`` chained calls ``state = fn(state, *args)`` (compiled
    beforehand), from a ``jax.profiler`` trace."""
    state = jax.block_until_ready(fn(state, *args))
    with tempfile.TemporaryDirectory() as trace_dir:
        with jax.profiler.trace(trace_dir, create_perfetto_trace=True):
            for _ in range(calls):
                state = fn(state, *args)
            jax.block_until_ready(state)
        trace_file = next(Path(trace_dir).rglob("*.trace.json.gz"))
        with gzip.open(trace_file) as f:
            trace = json.load(f)
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    return op_kind_ms(events, calls), state


def matmul_gflops(size: int = 1024, repeats: int = 7) -> float:
    """This machine's float32 matmul rate on one device (a ``size``-square product, median of
    ``repeats``): the yardstick for how far a training step is from the hardware's limit."""
    x = jax.random.normal(jax.random.PRNGKey(0), (size, size), jnp.float32)
    matmul = jax.jit(lambda a: a @ a)
    seconds(matmul, x)
    return 2 * size**3 / median_seconds(matmul, x, repeats=repeats) / 1e9


def matmul_share(ops_ms: dict[str, float]) -> float:
    """The matmuls' share of the operation time in :func:`op_kind_ms`'s ``ops_ms``."""
    return ops_ms["matmul"] / sum(ops_ms.values())
