"""``make paper``: the paper's Sec. VI protocol as sweeps, then every figure and table from them.

    .venv/bin/python experiments/paper.py [--budget smoke|small|paper] [--seeds 8]
        [--out results/paper/<budget>] [--scenarios 4v2 6v3 12v4] [--algos dsbm maddpg ...]
        [--currents off on] [--workers 2] [--report-only] [--dry-run]

The protocol: every algorithm (DSBM and the six baselines) on every scenario, with and without
current, ``--seeds`` seeds per sweep; plus the DSBM ablations (:data:`jaxauv.study.ablations.PAPER_ABLATIONS`: without
Dynamic-Switching Attention, without Dynamic-Switching Resampling, without reward reshaping, with
the best AUV ranked by the sample's own outcome on 4v2; literal Eq. 50 weights on 6v3), with
and without current; plus DSBM trained under HSARL (:data:`HSARL_VARIANTS`, global and local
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
import dataclasses
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

from jaxauv.config import ALGORITHMS
from jaxauv.study.ablations import PAPER_ABLATIONS

SCENARIOS = ("4v2", "6v3", "12v4")
#: DSBM under the HSARL hierarchy (paper Sec. IV), on the resilience scenario without current:
#: the critics' scope global (all alive AUVs) or local (the AUVs of one local controller)
HSARL_VARIANTS = {
    "hsarl-global": ["--hsarl", "--critic-scope", "all"],
    "hsarl-local": ["--hsarl", "--critic-scope", "local"],
}
#: where the resilience sweep (`jaxauv evaluate --hsarl`: link loss x failed AUVs) runs: every
#: algorithm's main run and the HSARL variants, current off
RESILIENCE_SCENARIO = "12v4"

#: XLA flags added for smoke-budget jobs. They are compile-bound (most of their time is
#: compiling), and backend optimisation level 0 cuts the compile time at the cost of a slower
#: run, which a smoke job barely has.
SMOKE_XLA_FLAGS = "--xla_backend_optimization_level=0"


def job_environment(budget: str) -> dict[str, str]:
    """The environment of a job's process: ours, plus :data:`SMOKE_XLA_FLAGS` on the smoke
    budget (after any XLA_FLAGS the user set, unless they already choose an optimisation level,
    as the test suite does)."""
    env = dict(os.environ)
    flags = env.get("XLA_FLAGS", "")
    if budget == "smoke" and "xla_backend_optimization_level" not in flags:
        env["XLA_FLAGS"] = f"{flags} {SMOKE_XLA_FLAGS}".strip()
    return env


@dataclasses.dataclass(frozen=True)
class Job:
    """One sweep of the protocol (a run directory)."""

    algo: str
    scenario: str
    current: str  # "on" | "off"
    ablation: str = ""

    @property
    def name(self) -> str:
        suffix = f"_{self.ablation}" if self.ablation else ""
        return f"{self.algo}_{self.scenario}_current-{self.current}{suffix}"

    @property
    def resilience(self) -> bool:
        """Whether the job ends with the resilience sweep under HSARL."""
        return (self.scenario == RESILIENCE_SCENARIO and self.current == "off"
                and self.ablation in ("", *HSARL_VARIANTS))

    def resilience_command(self, out: Path, summary_dir: Path) -> list[str]:
        return [sys.executable, "-m", "jaxauv.cli", "evaluate", "--run",
                str(out / "runs" / self.name), "--hsarl", "--summary-dir", str(summary_dir)]

    def command(self, out: Path, budget: str, seeds: int, summary_dir: Path) -> list[str]:
        run_dir = out / "runs" / self.name
        cmd = [sys.executable, "-m", "jaxauv.cli", "train", "--algo", self.algo, "--scenario",
               self.scenario, "--current", self.current, "--budget", budget, "--seeds",
               str(seeds), "--out", str(run_dir), "--no-progress", "--evaluate",
               "--summary-dir", str(summary_dir)]
        if self.ablation:
            cmd += ["--label", self.ablation]
        if self.algo == "dsbm" and not self.ablation:
            cmd.append("--references")  # scripted and random controllers, same metrics
        if (run_dir / "config.json").exists():
            cmd.append("--resume")
        if self.ablation in HSARL_VARIANTS:
            return cmd + HSARL_VARIANTS[self.ablation]
        return cmd + (PAPER_ABLATIONS[self.ablation].options() if self.ablation else [])


def plan(scenarios: list[str], algos: list[str], currents: list[str],
         ablations: bool = True) -> list[Job]:
    """The protocol's jobs, scenario by scenario (4v2 first: the cheapest), then the ablations."""
    jobs = [Job(a, s, c) for s in scenarios for c in currents for a in algos]
    if ablations and "dsbm" in algos:
        jobs += [Job("dsbm", scenario, c, ab) for c in currents
                 for ab, ablation in PAPER_ABLATIONS.items() for scenario in [ablation.scenario]
                 if scenario in scenarios]
    if "dsbm" in algos and RESILIENCE_SCENARIO in scenarios and "off" in currents:
        jobs += [Job("dsbm", RESILIENCE_SCENARIO, "off", variant) for variant in HSARL_VARIANTS]
    return jobs


def is_done(out: Path, job: Job) -> bool:
    run_dir = out / "runs" / job.name
    return ((run_dir / "evaluation.json").exists() and (run_dir / "episodes.json").exists()
            and (not job.resilience or (run_dir / "resilience.json").exists()))


def run_job(out: Path, job: Job, budget: str, seeds: int, summary_dir: Path
            ) -> tuple[Job, float, int]:
    """Run one job in a subprocess; its output goes to ``<run dir>/log.txt``."""
    run_dir = out / "runs" / job.name
    run_dir.mkdir(parents=True, exist_ok=True)
    tick = time.perf_counter()
    with open(run_dir / "log.txt", "a") as log:
        trained = (run_dir / "evaluation.json").exists() and (run_dir / "episodes.json").exists()
        code = 0 if trained else subprocess.call(job.command(out, budget, seeds, summary_dir),
                                                 stdout=log,
                                                 stderr=subprocess.STDOUT,
                                                 env=job_environment(budget))
        if code == 0 and job.resilience:
            code = subprocess.call(job.resilience_command(out, summary_dir), stdout=log,
                                   stderr=subprocess.STDOUT, env=job_environment(budget))
    return job, time.perf_counter() - tick, code


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", default="smoke", choices=("smoke", "fast", "small", "paper"))
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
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
    jobs = plan(args.scenarios, args.algos, args.currents, not args.no_ablations)
    unfinished = [j for j in jobs if not is_done(out, j)]
    print(f"paper protocol, budget {args.budget}, {args.seeds} seeds: {len(jobs)} sweeps, "
          f"{len(jobs) - len(unfinished)} already done; results in {out}")
    if args.dry_run:
        for job in unfinished:
            print(" ".join(job.command(out, args.budget, args.seeds, summary_dir)))
            if job.resilience:
                print(" ".join(job.resilience_command(out, summary_dir)))
        return
    todo = [] if args.report_only else unfinished
    failed = []
    with ThreadPoolExecutor(max_workers=args.workers) as pool, \
            tqdm(total=len(todo), unit="sweep") as bar:
        futures = [pool.submit(run_job, out, j, args.budget, args.seeds, summary_dir)
                   for j in todo]
        for future in as_completed(futures):
            job, seconds, code = future.result()
            status = "ok" if code == 0 else f"FAILED (exit {code}; see log.txt)"
            bar.write(f"{job.name}: {status} in {seconds:.0f} s")
            if code != 0:
                failed.append(job.name)
            bar.update(1)
    if not args.no_report:
        written = report.write_report(out, paper_budget=args.budget)
        print(f"report: {written}")
    if failed:
        raise SystemExit(f"{len(failed)} sweep(s) failed: {', '.join(failed)}")


if __name__ == "__main__":
    main()
