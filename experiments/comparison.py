"""Every cell of the fair comparison, one run at a time, in the order that gives the most for the
machine time spent (``make comparison``):

1. ``tune``: every algorithm tuned on 4v2 without current, under the shaped reward and under the
   paper's (``jaxauv tune``);
2. ``12v4``: 12v4 without current under both rewards, each algorithm retraining its 4v2 selection
   (``jaxauv tune --selected-from``: the same tuning budget for every algorithm);
3. ``ablations``: the cross-ablations on 4v2 and on 12v4 (with the 4v2 selections), shaped reward
   (``experiments/cross_ablations.py``);
4. ``current``: 4v2 and 12v4 with current, shaped reward, from the 4v2 selections;
5. ``encoders``: the mean-field critic offered to every flat-critic baseline
   (``<algo>-mean-field-encoder``), on 4v2 and 12v4;
6. ``current_paper``: 4v2 and 12v4 with current under the paper's reward, the last cells of
   the table.

Each run is its own process, so its summary records the command that made it. A cell whose
result exists is skipped, and one that was interrupted continues from its checkpoint, so the
whole comparison can be stopped and started again. Each run is printed with the time it should
take: the median wall time of the finished cells of the same algorithm and scenario (tuning
included for a tuning run; resumed cells, whose wall time covers only part of a run, left
out). When a cell finishes, the replay buffers of its checkpoints are released
(:func:`jaxauv.training.checkpoint.release`; gigabytes for an 8-seed 12v4 cell): the runs can still be
evaluated and plotted, not continued (``--keep-buffers`` keeps them). Then ``make docs``.

    python experiments/comparison.py [--stages tune 12v4 ablations current encoders
        current_paper]
        [--algos dsbm ...] [--budget small] [--cpu-devices 2] [--dry-run]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from jaxauv.study import summary

# scripts beside this one (their directory is on sys.path)
from jaxauv.study.ablations import CROSS_ABLATIONS, ENCODER_ABLATIONS
from jaxauv.training import checkpoint
from jaxauv.training.run_dir import EXPERIENCE

ALGORITHMS = ("dsbm", "maac", "matd3", "maddpg", "mappo", "maddpg_sac", "masac")
STAGES = ("tune", "12v4", "ablations", "current", "encoders", "current_paper")
#: the condition every algorithm is tuned in
TUNED_ON = "4v2"


@dataclasses.dataclass(frozen=True)
class Run:
    """One process of the comparison."""

    command: list[str]
    #: the summary whose presence means the run is done
    done: Path
    #: its run directories (their replay buffers are released when it finishes)
    directories: list[Path]
    #: the learner it trains, where and whether it tunes a grid first (for its time estimate)
    algo: str
    scenario: str
    current: bool
    tunes: bool


def tune_run(args: argparse.Namespace, algo: str, scenario: str, current: bool,
             reward: str) -> Run:
    """One ``jaxauv tune``: tuning in the 4v2 current-off condition, else retraining that
    condition's selection."""
    name = summary.condition_name(algo, scenario, current, reward, args.budget)
    out = args.runs / "tune" / name
    command = [str(Path(sys.executable).parent / "jaxauv"), "tune", "--algo", algo,
               "--scenario", scenario, "--current", "on" if current else "off",
               "--budget", args.budget, "--out", str(out), "--summary-dir", str(args.summary_dir),
               "--cpu-devices", str(args.cpu_devices), "--no-progress"]
    command += ["--precision-weight", "0"] if reward == "paper" else []
    tunes = (scenario, current) == (TUNED_ON, False)
    if not tunes:
        source = args.summary_dir / f"tuning_{source_name(args, algo, reward)}.json"
        command += ["--selected-from", str(source)]
    command += ["--resume"] if out.exists() else []
    return Run(command, args.summary_dir / f"learning_{name}_tuned.json",
               [out / "tuning", out / "report"], algo, scenario, current, tunes)


def source_name(args: argparse.Namespace, algo: str, reward: str) -> str:
    """The condition whose selection every other condition retrains."""
    return summary.condition_name(algo, TUNED_ON, False, reward, args.budget)


def ablation_run(args: argparse.Namespace, scenario: str, ablation: str) -> Run:
    """One cross-ablation from the 4v2 selection, shaped reward."""
    command = [sys.executable, str(Path(__file__).with_name("cross_ablations.py")),
               "--scenario", scenario, "--tuned-on", TUNED_ON, "--budget", args.budget,
               "--tuned", str(args.summary_dir), "--only", ablation,
               "--out", str(args.runs / "ablations"), "--summary-dir", str(args.summary_dir),
               "--cpu-devices", str(args.cpu_devices)]
    algo = CROSS_ABLATIONS[ablation].trained_algo
    name = summary.condition_name(algo, scenario, False, "shaped", args.budget)
    return Run(command, args.summary_dir / f"learning_{name}_ablation-{ablation}.json",
               [args.runs / "ablations" / f"{name}_{ablation}"], algo, scenario, False, False)


def runs_of(args: argparse.Namespace) -> list[Run]:
    """Every run of the chosen stages, in stage order (a selection before its retraining)."""
    runs: list[Run] = []
    for stage in (s for s in STAGES if s in args.stages):
        if stage in ("tune", "12v4"):
            scenario = TUNED_ON if stage == "tune" else "12v4"
            runs += [tune_run(args, algo, scenario, False, reward)
                     for reward in summary.REWARDS for algo in args.algos]
        elif stage in ("ablations", "encoders"):
            names = [a for a in CROSS_ABLATIONS
                     if (a in ENCODER_ABLATIONS) == (stage == "encoders")]
            runs += [ablation_run(args, scenario, ablation)
                     for scenario in (TUNED_ON, "12v4") for ablation in names
                     if CROSS_ABLATIONS[ablation].base in args.algos]
        elif stage in ("current", "current_paper"):
            reward = "shaped" if stage == "current" else "paper"
            runs += [tune_run(args, algo, scenario, True, reward)
                     for scenario in (TUNED_ON, "12v4") for algo in args.algos]
    return runs


def wall_times(cells: Sequence[Mapping[str, Any]]) -> dict[tuple, list[float]]:
    """The wall seconds of finished cells: ``("learning", algo, scenario, current)`` and
    ``("tuning", algo, scenario)`` -> every such cell's. Resumed cells are left out (their wall
    time covers the resumed chunks only)."""
    found: dict[tuple, list[float]] = {}
    for cell in cells:
        if cell.get("wall_seconds") is None or cell.get("resumed_at_chunk"):
            continue
        if cell["kind"] == "learning":
            key = ("learning", cell["algo"], cell["scenario"], bool(cell["current"]))
        elif cell["kind"] == "tuning":
            key = ("tuning", cell["algo"], cell["scenario"])
        else:
            continue
        found.setdefault(key, []).append(float(cell["wall_seconds"]))
    return found


def estimate_seconds(run: Run, walls: Mapping[tuple, list[float]]) -> float | None:
    """How long ``run`` should take: the median wall time of the finished learning cells of its
    algorithm and scenario (with its current, else with the other), plus that of its
    algorithm's tuning cells there when it tunes; ``None`` where none has finished."""
    learning = (walls.get(("learning", run.algo, run.scenario, run.current))
                or walls.get(("learning", run.algo, run.scenario, not run.current)))
    tuning = walls.get(("tuning", run.algo, run.scenario)) if run.tunes else []
    if not learning or tuning is None:
        return None
    return statistics.median(learning) + (statistics.median(tuning) if tuning else 0.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stages", nargs="+", default=list(STAGES), choices=STAGES)
    parser.add_argument("--algos", nargs="+", default=list(ALGORITHMS), choices=ALGORITHMS)
    parser.add_argument("--budget", default="small", choices=("smoke", "fast", "small", "paper"))
    parser.add_argument("--cpu-devices", type=int, default=1)
    parser.add_argument("--runs", type=Path, default=Path("runs"),
                        help="where the run directories go (tune/, ablations/)")
    parser.add_argument("--summary-dir", type=Path, default=summary.SUMMARY_DIR)
    parser.add_argument("--keep-buffers", action="store_true",
                        help="keep the replay buffers in finished cells' checkpoints")
    parser.add_argument("--dry-run", action="store_true", help="print the commands only")
    args = parser.parse_args()
    runs = runs_of(args)
    todo = [run for run in runs if not run.done.exists()]
    walls = wall_times(summary.load_all(args.summary_dir) if args.summary_dir.exists() else [])
    estimates = [estimate_seconds(run, walls) for run in todo]
    known = [e for e in estimates if e is not None]
    unknown = len(estimates) - len(known)
    print(f"{len(runs) - len(todo)} of {len(runs)} runs already done; {len(todo)} to run, "
          f"about {sum(known) / 3600:.1f} h by the wall times of finished cells like them"
          + (f" ({unknown} without an estimate)" if unknown else ""))
    start = time.perf_counter()
    for k, (run, estimate) in enumerate(zip(todo, estimates, strict=True), 1):
        shown = " ".join(run.command).replace(str(Path(sys.executable).parent) + "/", "")
        expected = "?" if estimate is None else f"{estimate / 60:.0f}"
        print(f"[{k}/{len(todo)}, {(time.perf_counter() - start) / 60:.0f} min, this one about "
              f"{expected} min] {shown}", flush=True)
        if args.dry_run:
            continue
        subprocess.run(run.command, check=True)
        if not args.keep_buffers:
            freed = sum(release_buffers(d) for d in run.directories)
            print(f"released {freed / 2**30:.1f} GiB of replay buffers", flush=True)


def release_buffers(run_dir: Path) -> int:
    """Free a finished run's checkpointed experience (bytes freed; 0 if it has none)."""
    if not (run_dir / "checkpoints").exists():
        return 0
    return checkpoint.release(run_dir / "checkpoints",
                              [("carry", "algo", name) for name in EXPERIENCE])


if __name__ == "__main__":
    main()
