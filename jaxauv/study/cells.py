"""How a results summary (a cell) reads on a page: its algorithm's label, its ablation, its layout
and config, and the groups of cells one table shows."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from jaxauv.config import (
    algo_config,
)
from jaxauv.study import ablations, summary
from jaxauv.study.markdown import (
    LABELS,
    SCENARIO_ORDER,
    interval,
    recipe_name,
)
from jaxauv.study.markdown import finite as _finite

BUDGET_ORDER = ("smoke", "fast", "small", "paper", "custom")


def hold_text(values: Mapping[str, Any]) -> str:
    """The hold accuracy (%) of one policy's values, ``-`` for a cell recorded before it was."""
    return interval(values["hold_accuracy"], 100) if "hold_accuracy" in values else "-"


def ablation_of(cell: Mapping[str, Any]) -> str | None:
    """The ablation a learning cell runs (its name's ``_ablation-`` part), or ``None``."""
    _, found, ablation = cell["name"].partition("_ablation-")
    return ablation if found else None


def ablation_base(cell: Mapping[str, Any]) -> str:
    """The algorithm whose tuned row an ablation changes: the one its name begins with
    (``maddpg-mean-field-critic`` changes MADDPG though DSBM's learner trains it), else the
    cell's own."""
    ablation = ablation_of(cell) or ""
    first = ablation.split("-", 1)[0]
    return first if first in LABELS else cell["algo"]


def algo_label(cell: Mapping[str, Any]) -> str:
    """The algorithm's name, marked when the cell is a tuned report (``jaxauv tune``) or an
    ablation."""
    name = LABELS.get(cell["algo"], cell["algo"])
    ablation = ablation_of(cell)
    if ablation is not None:
        return ablations.label(ablation) or f"{name}, {ablation}"
    recipe = recipe_name(cell)
    if recipe is not None:
        return f"{name} (recipe {recipe})"
    return f"{name} (tuned)" if cell["name"].endswith("_tuned") else name


def mean_of(values: Iterable[float | None]) -> float:
    """The mean of the finite ``values``; NaN when there are none."""
    finite = _finite(values)
    return float(np.mean(finite)) if finite.size else math.nan


def best_auv_of(cell: Mapping[str, Any]) -> str | None:
    """What ranked the best AUV of a DSBM cell (``AlgoConfig.best_auv``; ``None`` for the other
    algorithms, and for DSBM without attention). Cells whose layout does not record it ran the
    rule their config names, else ``"previous"``, the default when they were written."""
    if cell["algo"] != "dsbm" or cell.get("config", {}).get("algo.attention") is False:
        return None  # without attention no AUV is ranked
    return (cell["layout"].get("best_auv") or cell.get("config", {}).get("algo.best_auv")
            or "previous")


def layout_text(layout: Mapping[str, Any], best_auv: str | None = None) -> str:
    """A layout in words; ``best_auv`` (:func:`best_auv_of`) is named where it is the privileged
    ``"previous"`` rule."""
    actor = "shared actor" if layout["share_actor"] else "actor per AUV"
    critic = "shared critic" if layout["share_critic"] else "critic per AUV"
    state = f", critic on {layout['critic_state']}" if layout.get("critic_state") else ""
    encoder = ", mean-field critic" if layout.get("critic_encoder") == "mean_field" else ""
    privileged = ", best AUV by previous-step reward" if best_auv == "previous" else ""
    return f"{actor}, {critic}{state}{encoder}{privileged}"


def config_text(config: Mapping[str, Any], algo: str | None = None) -> str:
    """``config`` as ``"name value, ..."``; tau is left out for an on-policy ``algo`` (MAPPO
    has no target networks, so the tau its members carry is unused)."""
    unused = {"tau"} if algo is not None and algo_config(algo).on_policy else set()
    return ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                     for k, v in config.items() if k not in unused)


def group_key(cell: Mapping[str, Any]) -> tuple:
    scenario = cell["scenario"]
    order = SCENARIO_ORDER.index(scenario) if scenario in SCENARIO_ORDER else len(SCENARIO_ORDER)
    budget = BUDGET_ORDER.index(cell["budget"]) if cell["budget"] in BUDGET_ORDER else 9
    return (budget, order, scenario, bool(cell["current"]), cell["reward"] != "shaped",
            summary.protocol_of(cell))


def learning_groups(cells: Sequence[Mapping[str, Any]]) -> list[list[Mapping[str, Any]]]:
    """Learning cells grouped by condition (scenario, current, reward, budget), in order."""
    groups: dict[tuple, list] = {}
    for cell in cells:
        if cell["kind"] == "learning":
            groups.setdefault(group_key(cell), []).append(cell)
    return [sorted(groups[k], key=lambda c: -mean_of(c["accuracy"])) for k in sorted(groups)]
