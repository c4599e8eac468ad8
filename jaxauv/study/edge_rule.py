"""The tuning protocol's edge rule (``docs/comparison.md``, tuning protocol 2), as pure functions.

A tuning grid's numeric axes are finite. Where the selected configuration's value lies on an
axis's edge, its optimum may lie beyond it, so that axis grows one step past the edge, by the
grid's own spacing there: the ratio of the two outermost values where every value is positive
(a geometric axis), else their difference. The new point keeps the other axes at the
selection's values (one configuration per grown axis and round), and runs on the tuning seeds.
An axis grows at most ``max_extensions`` times, and never to a value its field refuses (e.g. a
tau above 1 or a negative noise scale). Selection then repeats over every configuration scored.

The rule ends with every selected value *interior* to its axis, at the rule's *limit* (grown
``max_extensions`` times), or at the field's *bound* (the next step is not a valid value).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

#: how a selected value lies on its axis once the rule has run
STATUSES = ("interior", "limit", "bound")


def rounded(value: float) -> float:
    """A grid value as grids and scores write it (6 significant digits)."""
    return float(f"{value:.6g}")


def step_past(values: Sequence[float], upward: bool) -> float:
    """The value one step past the upper (``upward``) or lower edge of an axis of two or more
    values, by the spacing of the two values at that edge."""
    ordered = sorted(values)
    if len(ordered) < 2:
        raise ValueError(f"an axis needs two values to have a spacing, not {list(values)}")
    edge, inner = (ordered[-1], ordered[-2]) if upward else (ordered[0], ordered[1])
    if ordered[0] > 0:
        return rounded(edge * (edge / inner))
    return rounded(edge + (edge - inner))


def edge_of(values: Sequence[float], value: float) -> str | None:
    """``"upper"`` or ``"lower"`` where ``value`` is an edge of an axis of two or more values,
    else ``None``."""
    if len(values) < 2:
        return None
    if rounded(value) == rounded(max(values)):
        return "upper"
    if rounded(value) == rounded(min(values)):
        return "lower"
    return None


def extensions(axes: Mapping[str, Sequence[float]], selected: Mapping[str, float],
               grown: Mapping[str, int], max_extensions: int,
               valid: Callable[[str, float], bool]) -> dict[str, float]:
    """``{axis: new value}`` for every axis whose selected value lies on an edge, that has grown
    fewer than ``max_extensions`` times, and whose next value ``valid`` accepts."""
    out = {}
    for name, values in axes.items():
        edge = edge_of(values, selected[name])
        if edge is None or grown.get(name, 0) >= max_extensions:
            continue
        value = step_past(values, edge == "upper")
        if valid(name, value):
            out[name] = value
    return out


def statuses(axes: Mapping[str, Sequence[float]], selected: Mapping[str, float],
             grown: Mapping[str, int], max_extensions: int,
             valid: Callable[[str, float], bool]) -> dict[str, str]:
    """How each selected value lies on its axis (:data:`STATUSES`) once no axis grows any more;
    raises if one would still grow (the rule has not finished)."""
    out = {}
    for name, values in axes.items():
        edge = edge_of(values, selected[name])
        if edge is None:
            out[name] = "interior"
        elif grown.get(name, 0) >= max_extensions:
            out[name] = "limit"
        elif not valid(name, step_past(values, edge == "upper")):
            out[name] = "bound"
        else:
            raise ValueError(f"axis {name} ({list(values)}) would still grow past "
                             f"{selected[name]}: the edge rule has not finished")
    return out


def points(selected: Mapping[str, float], grown_values: Mapping[str, float]
           ) -> list[dict[str, float]]:
    """The configurations one round adds: the selection with one grown axis moved to its new
    value, in the axes' order."""
    return [{**selected, name: value} for name, value in grown_values.items()]
