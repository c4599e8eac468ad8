"""Time to a tracking policy under several training recipes, one run at a time.

Each recipe (:data:`jaxauv.recipes.RECIPES`) changes only how the budget's learning is
bought: environments per member, steps, update-to-data ratio, batch size or width. Every run
records its learning curve (the greedy policy on fixed episodes after every chunk), and this
script writes its learning and ``time_to_accuracy`` summaries (label ``recipe-<name>``). Runs
that finished are read back, so an interrupted call resumes where it stopped.

    .venv/bin/python experiments/recipes.py --algo dsbm --scenario 4v2 \\
        --recipes small updates-4 ... [--seeds 8] [--cpu-devices 2] [--summary-dir DIR]

Compare the seconds only between recipes of one call: the machine is shared and its speed
drifts.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algo", default="dsbm")
    parser.add_argument("--scenario", default="4v2")
    parser.add_argument("--current", choices=("on", "off"), default="off")
    parser.add_argument("--recipes", nargs="+", required=True)
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--cpu-devices", type=int, default=1)
    parser.add_argument("--runs", type=Path, default=Path("runs/recipes"))
    parser.add_argument("--summary-dir", type=Path, default=Path("results/summary"))
    args = parser.parse_args(argv)

    from jaxauv.cli import use_cpu_devices

    use_cpu_devices(args.cpu_devices)
    from jaxauv import recipes

    for name in args.recipes:
        cfg = recipes.config(name, args.algo, args.scenario, args.current == "on", args.seeds)
        out = args.runs / f"{args.algo}_{args.scenario}_current-{args.current}_{name}"
        for path in recipes.run_and_summarise(cfg, out, f"recipe-{name}", args.summary_dir):
            print(f"wrote {path}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
