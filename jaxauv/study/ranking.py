"""Paired statistics of two cells on the same seeds, the ranking they give, and what the pages say
of it: a lead counts only where the 95% interval of the paired difference excludes zero."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from jaxauv.evaluation.metrics import t_interval
from jaxauv.study.cells import ablation_base, algo_label, mean_of
from jaxauv.study.markdown import (
    LABELS,
    interval,
)
from jaxauv.study.markdown import finite as _finite


def paired_change(cell: Mapping[str, Any], base: Mapping[str, Any] | None) -> str:
    """``cell``'s accuracy minus ``base``'s, seed by seed (points, mean ± 95% t), where both ran
    the same seeds; else "-"."""
    if base is None or base is cell or cell["seeds"] != base["seeds"]:
        return "-"
    return interval(_differences(cell, base))


def _differences(cell: Mapping[str, Any], base: Mapping[str, Any]) -> list[float | None]:
    """``cell``'s accuracy minus ``base``'s per seed, in points (``None`` where one is missing)."""
    return [None if a is None or b is None else 100 * (a - b)
            for a, b in zip(cell["accuracy"], base["accuracy"], strict=True)]


def paired_difference(cell: Mapping[str, Any], base: Mapping[str, Any]) -> tuple[float, float]:
    """``(mean, half)`` of ``cell``'s accuracy minus ``base``'s, seed by seed, in points."""
    found = [d for d in _differences(cell, base) if d is not None]
    return t_interval(np.asarray(found, np.float64))


def leads(cell: Mapping[str, Any], other: Mapping[str, Any]) -> bool:
    """Whether ``cell``'s accuracy is above ``other``'s beyond the 95% interval: of their paired
    per-seed difference where both ran the same seeds, else of each one's own mean (the
    intervals do not overlap)."""
    if cell["seeds"] == other["seeds"]:
        mean, half = paired_difference(cell, other)
        return bool(mean - half > 0)
    mean, half = t_interval(100 * _finite(cell["accuracy"]))
    other_mean, other_half = t_interval(100 * _finite(other["accuracy"]))
    return bool(mean - half > other_mean + other_half)


def ranking(cells: Sequence[Mapping[str, Any]], label: Callable[[Mapping[str, Any]], str]
            ) -> str:
    """``cells`` by mean accuracy, highest first, as ``label(cell) (mean)``; neighbours are
    joined by ">" where the first :func:`leads` the second and by "≈" where the difference is
    within the interval."""
    ordered = sorted(cells, key=lambda c: -mean_of(c["accuracy"]))
    text = [f"{label(ordered[0])} ({100 * mean_of(ordered[0]['accuracy']):.1f})"]
    for above, below in zip(ordered[:-1], ordered[1:], strict=True):
        text += [">" if leads(above, below) else "≈",
                 f"{label(below)} ({100 * mean_of(below['accuracy']):.1f})"]
    return " ".join(text)


def clear_leads(cells: Sequence[Mapping[str, Any]],
                label: Callable[[Mapping[str, Any]], str]) -> str:
    """Every pair of ``cells`` whose difference lies beyond the interval, neighbours in the
    ranking or not: for each cell, highest mean first, the cells below it that it
    :func:`leads`, as ``A leads B, C; ...`` ("none" where no pair does)."""
    ordered = sorted(cells, key=lambda c: -mean_of(c["accuracy"]))
    found = []
    for i, cell in enumerate(ordered):
        below = [label(other) for other in ordered[i + 1:] if leads(cell, other)]
        if below:
            found.append(f"{label(cell)} leads {', '.join(below)}")
    return "; ".join(found) if found else "none"


#: how a ranking's signs read, under every ranking
RANKING_NOTE = ('">": the left one\'s accuracy is higher beyond the 95% interval of the paired '
                'per-seed difference (of the two intervals where the seeds differ); "≈": '
                'within it. Every pair that differs beyond that interval:')


#: the tuned row the cross-ablations' gap column is measured from
GAP_BASE = "maddpg"


def gap_reading(found: Sequence[Mapping[str, Any]], tuned: Mapping[str, Mapping[str, Any]]
                ) -> list[str]:
    """What the cross-ablations say, one line each, computed from the paired gaps: DSBM's lead
    over :data:`GAP_BASE`, how much of it an ablation of DSBM keeps and how much of it a change
    to the base closes (where DSBM leads beyond the interval), and what a change to another
    baseline does to that baseline (always)."""
    lines: list[str] = []
    dsbm, rival = tuned.get("dsbm"), tuned.get(GAP_BASE)
    if dsbm is not None and rival is not None and dsbm["seeds"] == rival["seeds"]:
        lines += _lead_reading(found, dsbm, rival)
    for cell in found:
        base = ablation_base(cell)
        if base not in ("dsbm", GAP_BASE) and base in tuned \
                and tuned[base]["seeds"] == cell["seeds"]:
            change, change_half = paired_difference(cell, tuned[base])
            lines.append(f"- {algo_label(cell)} changes {LABELS[base]} by {change:+.1f} ± "
                         f"{change_half:.1f} points.")
    return lines


def _lead_reading(found: Sequence[Mapping[str, Any]], dsbm: Mapping[str, Any],
                  rival: Mapping[str, Any]) -> list[str]:
    """:func:`gap_reading`'s lines on DSBM's lead over :data:`GAP_BASE` (the tuned rows
    ``dsbm`` and ``rival``, on the same seeds)."""
    lead, half = paired_difference(dsbm, rival)
    name = LABELS[GAP_BASE]
    if not lead - half > 0:
        return [f"- DSBM does not lead {name} (tuned) here beyond the interval, so the "
                "ablations do not split a lead."]
    lines = [f"- DSBM (tuned) leads {name} (tuned) by {lead:.1f} ± {half:.1f} points."]
    for cell in found:
        if cell["seeds"] != dsbm["seeds"]:
            continue
        label, base = algo_label(cell), ablation_base(cell)
        if base == "dsbm":
            gap, gap_half = paired_difference(cell, rival)
            change, change_half = paired_difference(cell, dsbm)
            zero = "includes" if abs(change) <= change_half else "excludes"
            lines.append(f"- {label} keeps {gap / lead:.0%} of that lead ({gap:.1f} ± "
                         f"{gap_half:.1f} points); its change to DSBM is {change:+.1f} ± "
                         f"{change_half:.1f} points (the interval {zero} 0).")
        elif base == GAP_BASE:
            change, change_half = paired_difference(cell, rival)
            effect = "closing" if change >= 0 else "widening"
            lines.append(f"- {label} changes {name} by {change:+.1f} ± {change_half:.1f} "
                         f"points, {effect} the gap by {abs(change) / lead:.0%} of the lead.")
    return lines
