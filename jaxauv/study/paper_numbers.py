"""The numbers the paper reports (Sec. VI, Tables 2-5), read from one data file.

``jaxauv/data/paper_results.json`` is the only place they are written; the report, the learning
tables and the generated docs print them beside the measured values through :func:`paper_value`.
The paper reports 12v4 only (12 ET-AUVs, 4 targets), in percent.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

DATA = Path(__file__).resolve().parents[1] / "data" / "paper_results.json"

#: table name -> the data file's section; each section holds one list per condition
_TABLES = {
    "accuracy": ("tracking_accuracy_12v4_table5_percent", None),
    "consistency": ("strategy_consistency_12v4_without_current_table3",
                    "strategy_consistency_12v4_with_current_table4"),
}


@functools.cache
def load() -> dict[str, Any]:
    """The data file as a dict (read once)."""
    return json.loads(DATA.read_text())


def algorithm_ids() -> list[str]:
    """The paper's algorithm columns as :data:`jaxauv.config.ALGORITHMS` ids (``"maddpg_sac"``)."""
    return [name.lower().replace("-", "_") for name in load()["algorithms"]]


def paper_value(table: str, algo: str, current: bool, column: str | None = None) -> float | None:
    """The paper's 12v4 number for ``algo`` (``None`` where it reports none).

    Args:
        table: ``"accuracy"`` (Table 5, tracking accuracy %) or ``"consistency"`` (Tables 3-4).
        algo: an algorithm id, e.g. ``"dsbm"``.
        current: the condition with (Table 4, Table 5's second row) or without current.
        column: for ``"consistency"``: ``"all_different"``, ``"two_alike"`` or ``"all_alike"``.
    """
    if table not in _TABLES:
        raise ValueError(f"table={table!r} is invalid: must be one of {sorted(_TABLES)}")
    ids = algorithm_ids()
    if algo not in ids:
        return None
    data = load()
    if table == "accuracy":
        section = data[_TABLES[table][0]]
        values = section["with_current" if current else "without_current"]
    else:
        if column is None:
            raise ValueError("the consistency tables need a column: all_different, two_alike "
                             "or all_alike")
        values = data[_TABLES[table][int(bool(current))]][column]
    return float(values[ids.index(algo)])
