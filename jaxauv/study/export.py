"""The comparison's learning cells in marl-eval's JSON layout (``make export``).

marl-eval (instadeepai/marl-eval) reads one file of nested mappings::

    {environment: {task: {algorithm: {run: {"step_<i>": {"step_count": int, metric: [values]},
                                            ..., "absolute_metrics": {metric: [values]}}}}}}

Here the environment is ``jaxauv``; a task is a condition of the comparison
(``<scenario>_current-<on|off>_<reward>_<budget>``, with ``_protocol-<n>`` after the first tuning
protocol); an algorithm is a tuned report (its algorithm's name) or a mean-field-encoder row
(``<algo>-mean-field-encoder``); a run is one report seed (``seed_<s>``). The steps are the
points of the learning curve (``step_count``: transitions per member; the greedy accuracy, hold
accuracy, arrival step and distance error on the curve's episodes), and ``absolute_metrics``
holds the final evaluation's values of the same four (a metric missing a value anywhere in a task,
such as an arrival step where no AUV arrived, is left out of that task). marl-eval reads the steps of every
algorithm in a task by the first one's keys, so a task whose cells do not all carry curves of
the same points gets one step instead, the final evaluation at the run's last transition.

    python -m jaxauv.study.export [--summary-dir results/summary] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from jaxauv.config import budget
from jaxauv.study import summary
from jaxauv.study.ablations import ENCODER_ABLATIONS
from jaxauv.study.cells import ablation_of

#: marl-eval's environment name for every cell
ENVIRONMENT = "jaxauv"
#: the metrics of every step and of the absolute metrics, as the cells name them
METRICS = ("accuracy", "hold_accuracy", "arrival_step", "distance_error_m")
#: where ``make export`` writes, relative to the repository root
EXPORT_PATH = Path("results") / "marl_eval" / "comparison.json"


def task_of(cell: Mapping[str, Any]) -> str:
    """The marl-eval task of a cell: its condition."""
    current = "on" if cell["current"] else "off"
    condition = "_".join([cell["scenario"], f"current-{current}", cell["reward"], cell["budget"]])
    return summary.with_protocol(condition, summary.protocol_of(cell))


def algorithm_of(cell: Mapping[str, Any]) -> str | None:
    """The marl-eval algorithm of a cell of the comparison's table (``None`` for any other
    cell): a tuned report's algorithm, or ``<algo>-mean-field-encoder``."""
    if cell["kind"] != "learning":
        return None
    ablation = ablation_of(cell)
    if ablation in ENCODER_ABLATIONS:
        return ablation
    if ablation is None and cell["name"].endswith("_tuned"):
        return cell["algo"]
    return None


def final_transitions(cell: Mapping[str, Any]) -> int:
    """Transitions per member at the end of the cell's run (its curve's last point, else its
    budget's ``total_steps x num_envs``)."""
    if "curve" in cell:
        return int(cell["curve"]["transitions"][-1])
    cfg = budget(cell["budget"], algo=cell["algo"], scenario=cell["scenario"])
    return cfg.total_steps * cfg.num_envs


def run_of(cell: Mapping[str, Any], k: int, metrics: Sequence[str], with_curve: bool
           ) -> dict[str, Any]:
    """Seed ``k`` (its index in the cell) of a cell: its steps and absolute metrics."""
    final = {name: [cell[name][k]] for name in metrics}
    if with_curve:
        curve = cell["curve"]
        steps = {f"step_{i}": {"step_count": int(count),
                               **{name: [curve[name][k][i]] for name in metrics}}
                 for i, count in enumerate(curve["transitions"])}
    else:
        steps = {"step_0": {"step_count": final_transitions(cell), **final}}
    return {**steps, "absolute_metrics": final}


def complete_metrics(cells: Sequence[Mapping[str, Any]], with_curve: bool) -> list[str]:
    """The :data:`METRICS` every one of ``cells`` holds with a value for every seed (and curve
    point): marl-eval averages every metric it is given, so a metric with a missing value (an
    arrival step where no AUV arrived) is left out of the task."""
    def complete(values):
        return values is not None and all(v is not None for v in values)

    return [name for name in METRICS
            if all(complete(c.get(name)) and (not with_curve or all(
                complete(point) for point in c["curve"].get(name) or [None])) for c in cells)]


def table_cells(cells: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Mapping[str, Any]]]:
    """``task -> {algorithm: cell}`` of the comparison's table among ``cells``, both sorted."""
    tasks: dict[str, dict[str, Mapping[str, Any]]] = {}
    for cell in cells:
        algorithm = algorithm_of(cell)
        if algorithm is not None:
            tasks.setdefault(task_of(cell), {})[algorithm] = cell
    return {task: dict(sorted(found.items())) for task, found in sorted(tasks.items())}


def export(cells: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Every cell of the comparison's table among ``cells`` in marl-eval's layout."""
    out: dict[str, Any] = {}
    for task, found in table_cells(cells).items():
        points = {len(c["curve"]["transitions"]) if "curve" in c else 0 for c in found.values()}
        with_curve = len(points) == 1 and 0 not in points
        metrics = complete_metrics(list(found.values()), with_curve)
        out[task] = {algorithm: {f"seed_{s}": run_of(cell, k, metrics, with_curve)
                                 for k, s in enumerate(cell["seeds"])}
                     for algorithm, cell in found.items()}
    return {ENVIRONMENT: out}


def export_text(cells: Sequence[Mapping[str, Any]]) -> str:
    """:func:`export` of ``cells`` as the file holds it."""
    return json.dumps(export(cells), indent=1, allow_nan=False) + "\n"


def write(cells: Sequence[Mapping[str, Any]], path: str | Path = EXPORT_PATH) -> Path:
    """Write :func:`export` of ``cells`` to ``path``; return it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(export_text(cells))
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--summary-dir", type=Path, default=summary.SUMMARY_DIR,
                        help="the summaries to export (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=EXPORT_PATH,
                        help="the marl-eval JSON file to write (default: %(default)s)")
    args = parser.parse_args(argv)
    cells = summary.load_all(args.summary_dir)
    data = export(cells)
    path = write(cells, args.out)
    tasks = data[ENVIRONMENT]
    print(f"wrote {path}: {len(tasks)} tasks, "
          f"{sum(len(algorithms) for algorithms in tasks.values())} algorithm cells")


if __name__ == "__main__":
    main()
