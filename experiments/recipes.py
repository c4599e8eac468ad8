"""Time to a tracking policy under several training recipes, one run at a time.

Each recipe (:data:`jaxauv.study.recipes.RECIPES`) changes only how the budget's learning is
bought: environments per member, steps, update-to-data ratio, batch size or width. Every run
records its learning curve (the greedy policy on fixed episodes after every chunk), and this
script writes its learning and ``time_to_accuracy`` summaries (label ``recipe-<name>``). Runs
keep no checkpoint (saving the replay buffers costs seconds a chunk); runs that finished are
read back, so an interrupted call goes on from the first unfinished one.

    .venv/bin/python experiments/recipes.py --algos dsbm maac ... --scenario 4v2 \\
        --recipes small fast ... [--seeds 8] [--cpu-devices 2] [--summary-dir DIR] \\
        [--tuned [--tuned-on 4v2]]

Compare the seconds only between runs of one call (the generated page puts each call in a
table of its own): the machine is shared and its speed drifts.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algos", nargs="+", default=["dsbm"])
    parser.add_argument("--scenario", default="4v2")
    parser.add_argument("--current", choices=("on", "off"), default="off")
    parser.add_argument("--recipes", nargs="+", required=True,
                        help="recipe names (jaxauv.study.recipes.RECIPES); NAME:algo,algo runs one "
                             "for those algorithms only")
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--cpu-devices", type=int, default=1)
    parser.add_argument("--runs", type=Path, default=Path("runs/recipes"))
    parser.add_argument("--summary-dir", type=Path, default=Path("results/summary"))
    parser.add_argument("--tuned", action="store_true",
                        help="train each algorithm with its tuning's selection (its tuning "
                             "summary for the scenario, shaped reward, small budget)")
    parser.add_argument("--tuned-on", default=None, metavar="SCENARIO",
                        help="with --tuned: take the selection of this scenario's tuning "
                             "(default: --scenario's), as the comparison's 12v4 cells do")
    args = parser.parse_args(argv)

    from jaxauv.cli import use_cpu_devices

    use_cpu_devices(args.cpu_devices)
    from jaxauv.study import recipes

    # "NAME:algo,algo" runs recipe NAME for those algorithms only
    plan = [(entry.split(":")[0], set(entry.split(":")[1].split(",")) if ":" in entry else None)
            for entry in args.recipes]
    for algo in args.algos:
        selected = recipes.tuned_selection(algo, args.tuned_on or args.scenario,
                                           args.current == "on") if args.tuned else None
        for name, only in plan:
            if only is not None and algo not in only:
                continue
            cfg = recipes.config(name, algo, args.scenario, args.current == "on", args.seeds,
                                 selected)
            tag = f"{name}{'-tuned' if args.tuned else ''}"
            out = args.runs / f"{algo}_{args.scenario}_current-{args.current}_{tag}"
            for path in recipes.run_and_summarise(cfg, out, f"recipe-{tag}", args.summary_dir):
                print(f"wrote {path}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
