"""Do the algorithms learn to track? Every algorithm, 8 seeds each, on 4v2 and 12v4 with and
without current, one shared budget, beside the scripted controller and the random policy on the
same keys.

    .venv/bin/python experiments/check_learning.py [--seeds 8] [--algos dsbm maddpg ...]
        [--scenarios 4v2 12v4] [--currents off on] [--budget small]
        [--out results/check_learning/<budget>]

The sweeps are ``make paper``'s jobs (``experiments/paper.py``, one process per sweep, run
directories under ``<out>/runs``, resumable). Each trained sweep is then evaluated with
``jaxauv.training.run_dir.evaluate_run``: ``eval_envs`` greedy episodes of the run's length per seed;
the first algorithm's run of each scenario also runs the scripted and the random controllers on
the same keys. Columns, each the mean over seeds with its 95% Student-t interval:

* **accuracy**: steady-state tracking accuracy, the fraction of AUV-steps with |d - 80 m| <= 5 m
  over the second half of each episode ([300, 600) for the paper's 600 decisions);
* **|d - 80|**: mean distance error over the same window, m;
* **arrival**: mean first step within 100 m of the target (AUVs that arrive);
* **return**: episode return per AUV (environment reward units);
* **episodes to 90%**: training episodes until the return covered 90% of its way to its final
  value.

Writes ``check_learning.md`` (the table, the paper's Table 5 beside the 12v4 rows, the ranking
as measured) and ``check_learning.json`` into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

from jaxauv.config import ALGORITHMS
from jaxauv.evaluation.metrics import format_interval, t_interval
from jaxauv.evaluation.plots import ALGO_LABELS
from jaxauv.study import report
from jaxauv.study.paper_numbers import paper_value
from jaxauv.training import run_dir as results

#: column -> (key of an ``evaluate.summarise`` member, scale, format)
COLUMNS = {
    "accuracy %": ("tracking_accuracy", 100.0, ".1f"),
    "|d - 80| m": ("distance_error_mean_m", 1.0, ".1f"),
    "arrival step": ("arrival_step_mean", 1.0, ".0f"),
    "return": ("return_mean", 1.0, ".0f"),
}


def _interval(values, fmt: str) -> tuple[str, list[float]]:
    values = np.asarray([v for v in values if v is not None and math.isfinite(v)], np.float64)
    if not values.size:
        return "n/a", [math.nan, math.nan]
    mean, half = t_interval(values)
    return format_interval(values, fmt), [mean, half]


def row(members: list[dict], episodes_to_90: np.ndarray | None = None) -> dict:
    """Cells (text) and numbers ``[mean, half-width]`` of one policy's member summaries."""
    cells, numbers = {}, {}
    for column, (key, scale, fmt) in COLUMNS.items():
        values = [None if m[key] is None else m[key] * scale for m in members]
        cells[column], numbers[column] = _interval(values, fmt)
    if episodes_to_90 is not None:
        cells["episodes to 90%"], numbers["episodes to 90%"] = _interval(episodes_to_90, ".0f")
    else:
        cells["episodes to 90%"], numbers["episodes to 90%"] = "-", [math.nan, math.nan]
    return {"cells": cells, "numbers": numbers, "seeds": len(members),
            "per_seed_accuracy": [m["tracking_accuracy"] for m in members]}


def evaluated(run_dir: Path, references: bool) -> dict:
    """``episodes.json`` of a run, (re)computed when missing or lacking the references."""
    run = results.load_run(run_dir)
    episodes = report.load_episodes(run)
    if episodes is None or (references and "scripted" not in episodes):
        episodes = results.evaluate_run(run_dir, references=references)
    return episodes


def table(rows: dict[tuple[str, str], dict[str, dict]], budget: str) -> str:
    header = ["scenario", "current", "policy", "seeds", *COLUMNS, "episodes to 90%",
              "paper Table 5 %"]
    lines = [f"# Learning check: budget `{budget}`", "",
             "Mean ± 95% t-interval over seeds; steady state = the second half of each "
             "600-decision episode; scripted and random on the same keys.", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    ranking = []
    for (scenario, current), policies in rows.items():
        measured = []
        for name, entry in policies.items():
            paper = paper_value("accuracy", name, current == "on") if scenario == "12v4" \
                else None
            label = ALGO_LABELS.get(name, name)
            cells = [entry["cells"][c] for c in (*COLUMNS, "episodes to 90%")]
            lines.append(f"| {scenario} | {current} | {label} | {entry['seeds']} | "
                         + " | ".join(cells)
                         + f" | {'-' if paper is None else f'{paper:.2f}'} |")
            if name in ALGORITHMS:
                measured.append((entry["numbers"]["accuracy %"][0], label))
        order = " > ".join(f"{label} ({acc:.1f}%)" for acc, label in
                           sorted(measured, key=lambda x: -x[0] if math.isfinite(x[0]) else 0))
        ranking.append(f"- {scenario}, current {current}: {order}")
    return "\n".join(lines + ["", "Ranking by steady-state accuracy, as measured:", *ranking])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--algos", nargs="+", default=list(ALGORITHMS), choices=ALGORITHMS)
    parser.add_argument("--scenarios", nargs="+", default=["4v2", "12v4"])
    parser.add_argument("--currents", nargs="+", default=["off", "on"], choices=("off", "on"))
    parser.add_argument("--budget", default="small", choices=("smoke", "fast", "small", "paper"))
    parser.add_argument("--workers", type=int, default=1,
                        help="sweeps run at once (each uses every core already)")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--summary-dir", type=Path, default=None,
                        help="where the sweeps write their results summaries (default "
                             "<out>/summary; results/summary records them as the docs' data)")
    parser.add_argument("--table-only", action="store_true",
                        help="train nothing: tabulate the finished sweeps in --out")
    args = parser.parse_args()
    out = args.out or Path("results") / "check_learning" / args.budget
    if not args.table_only:
        subprocess.run([sys.executable, str(Path(__file__).parent / "paper.py"), "--budget",
                        args.budget, "--seeds", str(args.seeds), "--scenarios", *args.scenarios,
                        "--currents", *args.currents, "--algos", *args.algos, "--no-ablations",
                        "--workers", str(args.workers), "--no-report", "--out", str(out),
                        "--summary-dir", str(args.summary_dir or out / "summary")],
                       check=True)
    rows: dict[tuple[str, str], dict[str, dict]] = {}
    for scenario in args.scenarios:
        for current in args.currents:
            policies: dict[str, dict] = {}
            references = None
            for algo in args.algos:
                run_dir = out / "runs" / f"{algo}_{scenario}_current-{current}"
                if not (run_dir / "evaluation.json").exists():  # --table-only: not trained
                    print(f"not run: {run_dir}")
                    continue
                episodes = evaluated(run_dir, references=references is None)
                policies[algo] = row(episodes["learned"]["members"],
                                     report.episodes_to_fraction(results.load_run(run_dir)))
                references = references or episodes
            if references is None:
                continue
            for name in ("scripted", "random"):
                policies[name] = row(references[name]["members"])
            rows[(scenario, current)] = policies
    text = table(rows, args.budget)
    print(text)
    out.mkdir(parents=True, exist_ok=True)
    (out / "check_learning.md").write_text(text + "\n")
    (out / "check_learning.json").write_text(json.dumps(
        {f"{s}_current-{c}": v for (s, c), v in rows.items()}, indent=1))
    print(f"wrote {out / 'check_learning.md'}")


if __name__ == "__main__":
    main()
