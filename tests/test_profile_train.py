"""The operation kinds of a profiler trace (:mod:`jaxauv.study.profiling`, behind
``experiments/profile_train.py``), on hand-made trace events (nothing is compiled)."""

from __future__ import annotations

import pytest

from jaxauv.study import profiling


@pytest.mark.parametrize("name, kind", [
    ("dot.96", "matmul"), ("ynn_fusion.82", "matmul"), ("bitcast_gather_fusion.11", "gather/scatter"),
    ("scatter.3", "gather/scatter"), ("while.178", "while-loop"), ("copy.272", "copy"),
    ("transpose.1", "copy"), ("broadcast_add_fusion.10", "other"),
    ("ThunkExecutor::Execute", None), ("$api.py:2479 block_until_ready", None),
    ("SlinkyThreadPool::Await", None), ("PjitFunction(<lambda>)", None)])
def test_op_kind_names_each_compiled_operation(name, kind):
    assert profiling.op_kind(name) == kind


def test_op_kind_ms_sums_complete_events_per_call():
    events = [{"ph": "X", "name": "dot.1", "dur": 3000}, {"ph": "X", "name": "ynn_fusion.2", "dur": 1000},
              {"ph": "X", "name": "while.3", "dur": 500}, {"ph": "X", "name": "add_fusion", "dur": 1500},
              {"ph": "X", "name": "ThunkExecutor::Execute", "dur": 99_000},
              {"ph": "i", "name": "dot.1", "dur": 7000}]  # an instant event is not an operation
    ms = profiling.op_kind_ms(events, calls=2)
    assert ms == {"matmul": 2.0, "gather/scatter": 0.0, "while-loop": 0.25, "copy": 0.0,
                  "other": 0.75}
    assert profiling.matmul_share(ms) == pytest.approx(2.0 / 3.0)
