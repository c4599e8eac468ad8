"""Put the resilience sweeps of several runs side by side: one markdown table and one figure.

    .venv/bin/python experiments/compare_resilience.py RUN_DIR [RUN_DIR ...]
        [--out results/resilience.png]

Each run directory must hold the ``resilience.json`` that ``jaxauv evaluate --run DIR --hsarl``
writes (the same grid of link losses and failures for every run). The tables give the
steady-state accuracy and the share of targets tracked per policy (each run's learned policy, then the scripted controller of the
first run) at each number of failed AUVs and each link loss; the figure is
:func:`jaxauv.evaluation.plots.resilience` over all of them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from jaxauv.evaluation import plots
from jaxauv.study import report, resilience


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, default=Path("results") / "resilience.png")
    args = parser.parse_args()
    series = {}
    for run in args.runs:
        path = run / "resilience.json"
        if not path.exists():
            raise SystemExit(f"{path} does not exist: run `jaxauv evaluate --run {run} --hsarl`")
        result = json.loads(path.read_text())
        series[resilience.label_of(result)] = result
    grids = {(tuple(r["link_losses"]), tuple(r["failures"])) for r in series.values()}
    if len(grids) > 1:
        raise SystemExit(f"the runs were swept on different grids: {sorted(grids)}")
    first = next(iter(series.values()))
    print(f"{first['scenario']}, current {'on' if first['current'] else 'off'}; "
          f"{first['members']} seeds x {first['num_envs']} episodes per setting\n")
    print(report.resilience_table(series))
    print()
    print(report.resilience_table(series, "tracked"))
    written = plots.resilience(series, args.out, f"{first['scenario']} under HSARL")
    print(f"\nwrote {written}")


if __name__ == "__main__":
    main()
