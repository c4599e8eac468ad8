"""The two protocols as plans (:mod:`jaxauv.study.plans`): the paper's Sec. VI experiments
(``experiments/paper.py``) and the fair comparison (``experiments/comparison.py``), with what the
comparison knows of how long its runs take and what it frees after each."""

from __future__ import annotations

import json
import os
import statistics
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from jaxauv.config import reward_label
from jaxauv.study import summary
from jaxauv.study.ablations import CROSS_ABLATIONS, ENCODER_ABLATIONS, PAPER_ABLATIONS
from jaxauv.study.plans import JAXAUV, Step, Task
from jaxauv.study.tune import current_protocol

# ------------------------------------------------------------------------------ the paper
PAPER_SCENARIOS = ("4v2", "6v3", "12v4")
#: DSBM under the HSARL hierarchy (paper Sec. IV), on the resilience scenario without current:
#: the critics' scope global (all alive AUVs) or local (the AUVs of one local controller)
HSARL_VARIANTS: dict[str, dict[str, Any]] = {
    "hsarl-global": {"hsarl": True, "critic_scope": "all"},
    "hsarl-local": {"hsarl": True, "critic_scope": "local"},
}
#: where the resilience sweep (`jaxauv evaluate --hsarl`: link loss x failed AUVs) runs: every
#: algorithm's main run and the HSARL variants, current off
RESILIENCE_SCENARIO = "12v4"
#: XLA flags added for smoke-budget jobs. They are compile-bound (most of their time is
#: compiling), and backend optimisation level 0 cuts the compile time at the cost of a slower
#: run, which a smoke job barely has.
SMOKE_XLA_FLAGS = "--xla_backend_optimization_level=0"


def paper_environment(budget: str) -> dict[str, str]:
    """The environment of a job's process: ours, plus :data:`SMOKE_XLA_FLAGS` on the smoke
    budget (after any XLA_FLAGS the user set, unless they already choose an optimisation level,
    as the test suite does)."""
    env = dict(os.environ)
    flags = env.get("XLA_FLAGS", "")
    if budget == "smoke" and "xla_backend_optimization_level" not in flags:
        env["XLA_FLAGS"] = f"{flags} {SMOKE_XLA_FLAGS}".strip()
    return env


def paper_job_name(algo: str, scenario: str, current: str, ablation: str = "") -> str:
    """A sweep's run-directory name: ``<algo>_<scenario>_current-<on|off>[_<ablation>]``."""
    return f"{algo}_{scenario}_current-{current}" + (f"_{ablation}" if ablation else "")


def paper_job(out: Path, budget: str, seeds: int, summary_dir: Path, algo: str, scenario: str,
              current: str, ablation: str = "") -> Task:
    """One sweep of the protocol (``jaxauv train --evaluate``) and, on the resilience scenario
    without current, its resilience sweep (``jaxauv evaluate --hsarl``)."""
    run_dir = out / "runs" / paper_job_name(algo, scenario, current, ablation)
    options: dict[str, Any] = {
        "algo": algo, "scenario": scenario, "current": current, "budget": budget,
        "seeds": seeds, "out": run_dir, "progress": False, "evaluate": True,
        "summary_dir": summary_dir, "label": ablation or None,
        "references": True if algo == "dsbm" and not ablation else None,  # the references, once
        "resume": (run_dir / "config.json").exists() or None,
        **HSARL_VARIANTS.get(ablation, {})}
    changes = tuple(PAPER_ABLATIONS[ablation].options()) if ablation in PAPER_ABLATIONS else ()
    train = Step(JAXAUV + ("train",), options, (run_dir / "evaluation.json",
                                                run_dir / "episodes.json"), changes,
                 (run_dir,), algo, scenario, current == "on")
    if not (scenario == RESILIENCE_SCENARIO and current == "off"
            and ablation in ("", *HSARL_VARIANTS)):
        return (train,)
    resilience = Step(JAXAUV + ("evaluate",), {"run": run_dir, "hsarl": True,
                                               "summary_dir": summary_dir},
                      (run_dir / "resilience.json",))
    return (train, resilience)


def paper_plan(out: Path, budget: str, seeds: int, summary_dir: Path, scenarios: Sequence[str],
               algos: Sequence[str], currents: Sequence[str], ablations: bool = True
               ) -> list[Task]:
    """The protocol's jobs, scenario by scenario (4v2 first: the cheapest), then the DSBM
    ablations (:data:`jaxauv.study.ablations.PAPER_ABLATIONS`), then DSBM under HSARL."""
    def job(algo, scenario, current, ablation=""):
        return paper_job(out, budget, seeds, summary_dir, algo, scenario, current, ablation)

    jobs = [job(a, s, c) for s in scenarios for c in currents for a in algos]
    if ablations and "dsbm" in algos:
        jobs += [job("dsbm", ablation.scenario, c, name) for c in currents
                 for name, ablation in PAPER_ABLATIONS.items() if ablation.scenario in scenarios]
    if "dsbm" in algos and RESILIENCE_SCENARIO in scenarios and "off" in currents:
        jobs += [job("dsbm", RESILIENCE_SCENARIO, "off", variant) for variant in HSARL_VARIANTS]
    return jobs


# ------------------------------------------------------------------------------ the comparison
#: the comparison's algorithms, in the order its runs take them
COMPARISON_ALGORITHMS = ("dsbm", "maac", "matd3", "maddpg", "mappo", "maddpg_sac", "masac")
COMPARISON_STAGES = ("tune", "12v4", "ablations", "current", "encoders", "current_paper")
#: the comparison's scenarios: the one it tunes on first, then the large one
COMPARISON_SCENARIOS = ("4v2", "12v4")
#: the scenario the first stage tunes on
TUNED_ON = "4v2"


def tuning_step(runs: Path, summary_dir: Path, budget: str, cpu_devices: int, algo: str,
                scenario: str, current: bool, reward: str) -> Step:
    """One ``jaxauv tune``: tuning in a scenario without current, else retraining the selection
    of that scenario without current (under the current tuning protocol)."""
    protocol = current_protocol()
    name = summary.condition_name(algo, scenario, current, reward, budget)
    out = runs / "tune" / summary.with_protocol(name, protocol)
    tunes = not current
    source = summary.with_protocol(
        summary.cell_name("tuning", algo, scenario, False, reward, budget), protocol)
    report = summary.with_protocol(
        summary.cell_name("learning", algo, scenario, current, reward, budget), protocol) + "_tuned"
    options = {"algo": algo, "scenario": scenario, "current": "on" if current else "off",
               "budget": budget, "out": out, "summary_dir": summary_dir,
               "cpu_devices": cpu_devices, "progress": False,
               "precision_weight": 0.0 if reward == "paper" else None,
               "selected_from": None if tunes else summary_dir / f"{source}.json",
               "resume": out.exists() or None}
    return Step(JAXAUV + ("tune",), options, (summary_dir / f"{report}.json",),
                directories=(out,), algo=algo, scenario=scenario,
                current=current, tunes=tunes)


def cross_ablation_step(runs: Path, summary_dir: Path, budget: str, cpu_devices: int,
                        scenario: str, ablation: str) -> Step:
    """One cross-ablation from its base algorithm's selection in ``scenario``, shaped reward
    (so that it differs from that algorithm's tuned row in the ablated part only)."""
    algo = CROSS_ABLATIONS[ablation].trained_algo
    name = summary.with_protocol(
        summary.condition_name(algo, scenario, False, reward_label(None), budget),
        current_protocol())
    options = {"scenario": scenario, "budget": budget,
               "tuned": summary_dir, "only": ablation, "out": runs / "ablations",
               "summary_dir": summary_dir, "cpu_devices": cpu_devices}
    return Step(("-m", "jaxauv.study.cross_ablations"), options,
                (summary_dir / f"learning_{name}_ablation-{ablation}.json",),
                directories=(runs / "ablations" / f"{name}_{ablation}",), algo=algo,
                scenario=scenario)


def comparison_plan(stages: Sequence[str], algos: Sequence[str], budget: str, cpu_devices: int,
                    runs: Path, summary_dir: Path,
                    scenarios: Sequence[str] = COMPARISON_SCENARIOS) -> list[Step]:
    """Every run of the chosen stages in the chosen scenarios, in stage order (a selection
    before its retraining). A retraining with current and a cross-ablation read their own
    scenario's selection without current, so each scenario's part is complete on its own."""
    unknown = sorted(set(scenarios) - set(COMPARISON_SCENARIOS))
    if unknown:
        raise ValueError(f"not a scenario of the comparison: {', '.join(unknown)} "
                         f"(choose from {', '.join(COMPARISON_SCENARIOS)})")

    def tuning(algo, scenario, current, reward):
        return tuning_step(runs, summary_dir, budget, cpu_devices, algo, scenario, current,
                           reward)

    steps: list[Step] = []
    for stage in (s for s in COMPARISON_STAGES if s in stages):
        if stage in ("tune", "12v4"):
            scenario = TUNED_ON if stage == "tune" else "12v4"
            steps += [tuning(algo, scenario, False, reward)
                      for reward in summary.REWARDS for algo in algos]
        elif stage in ("ablations", "encoders"):
            names = [a for a in CROSS_ABLATIONS
                     if (a in ENCODER_ABLATIONS) == (stage == "encoders")]
            steps += [cross_ablation_step(runs, summary_dir, budget, cpu_devices, scenario, name)
                      for scenario in COMPARISON_SCENARIOS for name in names
                      if CROSS_ABLATIONS[name].base in algos]
        elif stage in ("current", "current_paper"):
            reward = "shaped" if stage == "current" else "paper"
            steps += [tuning(algo, scenario, True, reward)
                      for scenario in COMPARISON_SCENARIOS for algo in algos]
    return [step for step in steps if step.scenario in scenarios]


def wall_times(cells: Sequence[Mapping[str, Any]]) -> dict[tuple, list[float]]:
    """The wall seconds of finished cells: ``("learning", algo, scenario, current, protocol)``
    and ``("tuning", algo, scenario, protocol)`` -> every such cell's (a tuning's cost depends
    on its protocol's seeds and rounds; a report's on the code that ran it, which the protocol
    dates). Resumed cells are left out (their wall time covers the resumed chunks only)."""
    found: dict[tuple, list[float]] = {}
    for cell in cells:
        if cell.get("wall_seconds") is None or cell.get("resumed_at_chunk"):
            continue
        if cell["kind"] == "learning":
            key = ("learning", cell["algo"], cell["scenario"], bool(cell["current"]),
                   summary.protocol_of(cell))
        elif cell["kind"] == "tuning":
            key = ("tuning", cell["algo"], cell["scenario"], summary.protocol_of(cell))
        else:
            continue
        found.setdefault(key, []).append(float(cell["wall_seconds"]))
    return found


def earlier_code_factor(scenario: str, walls: Mapping[tuple, list[float]]) -> float:
    """How long a report in ``scenario`` takes under the current tuning protocol relative to one
    recorded under an earlier protocol (by older code, whose speed-ups grew with the swarm): the
    median, over the algorithm and current combinations of ``scenario`` with learning cells of
    both, of the ratio of their median wall times; over every scenario's where ``scenario`` has
    none, and 1 where no scenario has any."""
    protocol = current_protocol()
    ratios: dict[str, list[float]] = {}
    for key, seconds in walls.items():
        now = walls.get((*key[:4], protocol))
        if key[0] == "learning" and key[4] != protocol and now:
            ratios.setdefault(key[2], []).append(
                statistics.median(now) / statistics.median(seconds))
    found = ratios.get(scenario) or [r for values in ratios.values() for r in values]
    return statistics.median(found) if found else 1.0


def report_seconds(algo: str, scenario: str, current: bool, walls: Mapping[tuple, list[float]]
                   ) -> float | None:
    """A report's expected wall time: the median of the finished learning cells of ``algo`` in
    ``scenario`` with ``current`` (else with the other current) under the current tuning
    protocol; where there are none, the median of the earlier protocols' cells scaled by
    :func:`earlier_code_factor`. ``None`` where neither exists."""
    protocol = current_protocol()
    for with_current in (current, not current):
        if now := walls.get(("learning", algo, scenario, with_current, protocol)):
            return statistics.median(now)
    for with_current in (current, not current):
        earlier = [wall for (kind, *key), seconds in walls.items()
                   if kind == "learning" and key[:3] == [algo, scenario, with_current]
                   and key[3] != protocol for wall in seconds]
        if earlier:
            return statistics.median(earlier) * earlier_code_factor(scenario, walls)
    return None


def estimate_seconds(step: Step, walls: Mapping[tuple, list[float]]) -> float | None:
    """How long ``step`` should take: its report's time (:func:`report_seconds`), plus, when it
    tunes, the median of its algorithm's tuning cells in its scenario under the current tuning
    protocol. A scenario where the algorithm has no such tuning yet takes the ratio of tuning
    to report time from the other scenarios it was tuned in (a tuning trains a fixed number of
    members of the same budget, so its cost scales with a report's). ``None`` where neither is
    known."""
    learning = report_seconds(step.algo, step.scenario, step.current, walls)
    if learning is None or not step.tunes:
        return learning
    protocol = current_protocol()
    if tuning := walls.get(("tuning", step.algo, step.scenario, protocol)):
        return learning + statistics.median(tuning)
    ratios = [statistics.median(seconds) / report
              for (kind, algo, scenario, *tuned_under), seconds in walls.items()
              if kind == "tuning" and algo == step.algo and tuned_under == [protocol]
              and (report := report_seconds(algo, scenario, False, walls))]
    return learning * (1 + statistics.median(ratios)) if ratios else None


def finished_stage_seconds(step: Step) -> float:
    """The wall seconds already spent on ``step``'s finished stages: the ``wall_seconds`` in the
    ``provenance.json`` of every run directory of its directories that has its ``summary.txt``
    (a tuning resumed after its grid parts or extensions; 0 for a step not started)."""
    from jaxauv.training.run_dir import run_directories

    spent = 0.0
    for folder in step.directories:
        for run_dir in run_directories(folder):
            provenance = run_dir / "provenance.json"
            if (run_dir / "summary.txt").exists() and provenance.exists():
                spent += float(json.loads(provenance.read_text()).get("wall_seconds") or 0.0)
    return spent


def seconds_left(step: Step, walls: Mapping[tuple, list[float]]) -> float | None:
    """:func:`estimate_seconds` less :func:`finished_stage_seconds`: what a step resumed after
    finished stages still needs. Not below its report's time when it tunes (a tuning's report
    is its last stage, so a step that is not done still has it to run); ``None`` where there is
    no estimate."""
    estimate = estimate_seconds(step, walls)
    spent = finished_stage_seconds(step)
    if estimate is None or not spent:
        return estimate
    report = report_seconds(step.algo, step.scenario, step.current, walls) if step.tunes else None
    return max(estimate - spent, report or 0.0)


def remaining_cost(cells: Sequence[Mapping[str, Any]], budget: str
                   ) -> tuple[int, int, float, int]:
    """What the comparison's plan at ``budget`` still needs, judged from ``cells`` (a step is
    done when a cell of its output's name is among them): ``(runs left, runs in all, seconds
    of the runs left that have an estimate, runs left without one)``, the estimates by
    :func:`estimate_seconds` from the cells' wall times."""
    names = {cell.get("name") for cell in cells}
    steps = comparison_plan(COMPARISON_STAGES, COMPARISON_ALGORITHMS, budget, 1, Path("runs"),
                            summary.SUMMARY_DIR)
    todo = [step for step in steps if not all(path.stem in names for path in step.done)]
    return (len(todo), len(steps), *plan_cost(todo, wall_times(cells)))


def plan_cost(steps: Sequence[Step], walls: Mapping[tuple, list[float]],
              estimate: Callable[[Step, Mapping[tuple, list[float]]], float | None]
              = estimate_seconds) -> tuple[float, int]:
    """``(seconds of the steps that have an estimate, steps without one)`` by ``estimate``
    (:func:`estimate_seconds`, or :func:`seconds_left` to count finished stages as spent)."""
    estimates = [estimate(step, walls) for step in steps]
    known = [e for e in estimates if e is not None]
    return float(sum(known)), len(estimates) - len(known)


def release_buffers(folder: Path) -> int:
    """Free the checkpointed experience of the finished runs in ``folder`` (a run directory, or
    a tuning's directory of stages and parts; bytes freed, 0 if none has any)."""
    from jaxauv.training import checkpoint
    from jaxauv.training.run_dir import EXPERIENCE, run_directories

    return sum(checkpoint.release(run_dir / "checkpoints",
                                  [("carry", "algo", name) for name in EXPERIENCE])
               for run_dir in run_directories(folder) if (run_dir / "checkpoints").exists())
