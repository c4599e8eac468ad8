"""``make paper``: the paper's Sec. VI protocol as sweeps, then every figure and table from them.

    .venv/bin/python experiments/paper.py [--budget smoke|small|paper] [--seeds 8]
        [--out results/paper/<budget>] [--scenarios 4v2 6v3 12v4] [--algos dsbm maddpg ...]
        [--currents off on] [--workers 2] [--report-only] [--dry-run]

The protocol: every algorithm (DSBM and the six baselines) on every scenario, with and without
current, ``--seeds`` seeds per sweep; plus the DSBM ablations (:data:`jaxauv.study.ablations.PAPER_ABLATIONS`: without
Dynamic-Switching Attention, without Dynamic-Switching Resampling, without reward reshaping, with
the best AUV ranked by the sample's own outcome on 4v2; literal Eq. 50 weights on 6v3), with
and without current; plus DSBM trained under HSARL (:data:`jaxauv.study.protocols.HSARL_VARIANTS`, global and local
critic scope) on 12v4 without current, where every algorithm's run then gets the resilience
sweep under HSARL (`jaxauv evaluate --hsarl`: link loss x failed AUVs, with the scripted
controller on the same keys). Each run is ``jaxauv train ... --evaluate`` in its own process (a run
directory under ``<out>/runs``), ``--workers`` at a time: XLA compiles on one core, so two
processes use a 2-core machine fully. A killed ``make paper`` resumes: finished runs are skipped
and an interrupted one continues from its last checkpoint (``--dry-run`` lists what would run).
Each sweep writes its results summaries (:mod:`jaxauv.study.summary`) into ``--summary-dir``. The
report (figures, markdown tables beside the paper's numbers) is then written by
:mod:`jaxauv.study.report` into ``<out>``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from jaxauv.config import ALGORITHMS
from jaxauv.study.plans import run_plan
from jaxauv.study.protocols import PAPER_SCENARIOS, paper_environment, paper_plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", default="smoke", choices=("smoke", "fast", "small", "paper"))
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--scenarios", nargs="+", default=list(PAPER_SCENARIOS),
                        choices=PAPER_SCENARIOS)
    parser.add_argument("--algos", nargs="+", default=list(ALGORITHMS), choices=ALGORITHMS)
    parser.add_argument("--currents", nargs="+", default=["off", "on"], choices=("off", "on"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--summary-dir", type=Path, default=None,
                        help="where each sweep writes its results summaries (default "
                             "<out>/summary; results/summary records them as the docs' data)")
    parser.add_argument("--no-ablations", action="store_true", help="skip the DSBM ablations")
    parser.add_argument("--no-report", action="store_true",
                        help="run the sweeps only (experiments/check_learning.py tabulates them)")
    parser.add_argument("--report-only", action="store_true",
                        help="write the report from the finished runs, run nothing")
    parser.add_argument("--dry-run", action="store_true",
                        help="print the command of every unfinished sweep, run nothing")
    args = parser.parse_args()
    from tqdm.auto import tqdm

    from jaxauv.study import report

    out = args.out or Path("results") / "paper" / args.budget
    summary_dir = args.summary_dir or out / "summary"
    jobs = paper_plan(out, args.budget, args.seeds, summary_dir, args.scenarios, args.algos,
                      args.currents, not args.no_ablations)
    unfinished = [job for job in jobs if not all(step.finished for step in job)]
    print(f"paper protocol, budget {args.budget}, {args.seeds} seeds: {len(jobs)} sweeps, "
          f"{len(jobs) - len(unfinished)} already done; results in {out}")
    if args.dry_run:
        for job in unfinished:
            for step in job:
                if not step.finished:
                    print(" ".join(step.argv()))
        return
    todo = [] if args.report_only else unfinished
    with tqdm(total=len(todo), unit="sweep") as bar:
        def after(job, seconds: float, code: int) -> None:
            status = "ok" if code == 0 else f"FAILED (exit {code}; see log.txt)"
            bar.write(f"{job[0].directories[0].name}: {status} in {seconds:.0f} s")
            bar.update(1)

        failed = run_plan(todo, workers=args.workers, log_of=lambda job: job[0].directories[0]
                          / "log.txt", env=paper_environment(args.budget), after=after)
    if not args.no_report:
        written = report.write_report(out, paper_budget=args.budget)
        print(f"report: {written}")
    if failed:
        raise SystemExit(f"{len(failed)} sweep(s) failed: "
                         f"{', '.join(job[0].directories[0].name for job in failed)}")


if __name__ == "__main__":
    main()
