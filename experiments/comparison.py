"""Every cell of the fair comparison, one run at a time, in the order that gives the most for the
machine time spent (``make comparison``), under the current tuning protocol
(``docs/comparison.md``):

1. ``tune``: every algorithm tuned on 4v2 without current, under the shaped reward and under the
   paper's (``jaxauv tune``);
2. ``12v4``: every algorithm tuned on 12v4 without current, under both rewards;
3. ``ablations``: the cross-ablations on 4v2 and on 12v4 (with the 4v2 selections), shaped reward
   (:mod:`jaxauv.study.cross_ablations`);
4. ``current``: 4v2 and 12v4 with current, shaped reward, each retraining the selection of its
   scenario without current (``jaxauv tune --selected-from``);
5. ``encoders``: the mean-field critic offered to every flat-critic baseline
   (``<algo>-mean-field-encoder``), on 4v2 and 12v4;
6. ``current_paper``: 4v2 and 12v4 with current under the paper's reward, the last cells of
   the table.

Each run is its own process, so its summary records the command that made it. A cell whose
result exists is skipped, and one that was interrupted continues from its checkpoint, so the
whole comparison can be stopped and started again. Each run is printed with the time it should
take: the median wall time of the finished cells of the same algorithm and scenario (tuning
included for a tuning run; resumed cells, whose wall time covers only part of a run, left
out), less the wall time of the stages a resumed tuning has already finished. When a cell
finishes, the replay buffers of its checkpoints are released
(:func:`jaxauv.training.checkpoint.release`; gigabytes for an 8-seed 12v4 cell): the runs can
still be evaluated and plotted, not continued (``--keep-buffers`` keeps them). Then ``make
docs``.

    python experiments/comparison.py [--stages tune 12v4 ablations current encoders
        current_paper]
        [--algos dsbm ...] [--scenarios 4v2 12v4] [--budget small] [--cpu-devices 2]
        [--dry-run]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from jaxauv.study import summary
from jaxauv.study.plans import run_plan
from jaxauv.study.protocols import (
    COMPARISON_ALGORITHMS,
    COMPARISON_SCENARIOS,
    COMPARISON_STAGES,
    comparison_plan,
    plan_cost,
    release_buffers,
    seconds_left,
    wall_times,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stages", nargs="+", default=list(COMPARISON_STAGES),
                        choices=COMPARISON_STAGES)
    parser.add_argument("--algos", nargs="+", default=list(COMPARISON_ALGORITHMS),
                        choices=COMPARISON_ALGORITHMS)
    parser.add_argument("--scenarios", nargs="+", default=list(COMPARISON_SCENARIOS),
                        choices=COMPARISON_SCENARIOS,
                        help="the scenarios' runs only (each scenario's part is complete alone)")
    parser.add_argument("--budget", default="small", choices=("smoke", "fast", "small", "paper"))
    parser.add_argument("--cpu-devices", type=int, default=1)
    parser.add_argument("--runs", type=Path, default=Path("runs"),
                        help="where the run directories go (tune/, ablations/)")
    parser.add_argument("--summary-dir", type=Path, default=summary.SUMMARY_DIR)
    parser.add_argument("--keep-buffers", action="store_true",
                        help="keep the replay buffers in finished cells' checkpoints")
    parser.add_argument("--dry-run", action="store_true", help="print the commands only")
    args = parser.parse_args()
    steps = comparison_plan(args.stages, args.algos, args.budget, args.cpu_devices, args.runs,
                            args.summary_dir, args.scenarios)
    todo = [step for step in steps if not step.finished]
    walls = wall_times(summary.load_all(args.summary_dir) if args.summary_dir.exists() else [])
    seconds, unknown = plan_cost(todo, walls, seconds_left)
    print(f"{len(steps) - len(todo)} of {len(steps)} runs already done; {len(todo)} to run, "
          f"about {seconds / 3600:.1f} h by the wall times of finished cells like them"
          + (f" ({unknown} without an estimate)" if unknown else ""))
    start = time.perf_counter()

    def before(index: int, count: int, task) -> None:
        estimate = seconds_left(task[0], walls)
        expected = "?" if estimate is None else f"{estimate / 60:.0f}"
        print(f"[{index + 1}/{count}, {(time.perf_counter() - start) / 60:.0f} min, this one "
              f"about {expected} min] {task[0].shown()}", flush=True)

    def after(task, seconds: float, code: int) -> None:
        if code == 0 and not args.keep_buffers:
            freed = sum(release_buffers(d) for d in task[0].directories)
            print(f"released {freed / 2**30:.1f} GiB of replay buffers", flush=True)

    if args.dry_run:
        for index, step in enumerate(todo):
            before(index, len(todo), (step,))
        return
    run_plan([(step,) for step in todo], before=before, after=after, stop_on_failure=True)


if __name__ == "__main__":
    main()
