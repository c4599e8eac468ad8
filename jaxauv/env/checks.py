"""The one error every ``validate()`` of a config raises (the field, its value, what is
allowed), and the checks they share."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def fail(owner: str, field: str, value: Any, allowed: str) -> None:
    """Raise the ``ValueError`` every ``validate()`` raises: the field, its value, what is allowed."""
    raise ValueError(f"{owner}.{field}={value!r} is invalid: {allowed}")


def check_positive(owner: str, obj: Any, names: tuple[str, ...], integer: bool) -> None:
    """:func:`fail` unless each field ``names`` of ``obj`` is a positive integer (or number)."""
    for name in names:
        value = getattr(obj, name)
        ok = (isinstance(value, int) and not isinstance(value, bool)) if integer else \
            (isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value))
        if not ok or value <= 0:
            fail(owner, name, value, f"must be a positive {'integer' if integer else 'number'}")


def is_int(value: Any) -> bool:
    """An integer (Python or numpy), and not a ``bool``."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool)
