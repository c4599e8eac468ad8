"""An equal tuning budget for every algorithm: ``jaxauv tune`` (and ``make tune``).

Every algorithm's grid lives in one file, ``jaxauv/data/tuning_grids.json``, fixed before any
result was seen: the same number of configurations for each (lr x tau x one knob of its own;
MAPPO, which has no tau, lr x two of its own), the same tuning seeds, the same edge rule. A
tuning run (tuning protocol 2, ``docs/comparison.md``) is:

1. **Tuning**: every configuration of the grid on the tuning seeds, as one vmapped program
   (every knob is an :class:`jaxauv.algos.common.HParams` leaf). Each configuration is scored
   by its mean steady-state accuracy over the tuning seeds (ties: the lower mean
   ``|d - 80 m|``); the best one is selected.
2. **Edge extensions** (:mod:`jaxauv.study.edge_rule`): while the selection lies on the edge of
   an axis that may still grow, the selection with that axis one step past its edge runs on the
   tuning seeds (one program per round, ``DIR/extension-<round>``), and selection repeats over
   every configuration scored.

   A stage whose members' state (replay buffers, :mod:`jaxauv.training.memory`) would take more
   than :data:`jaxauv.training.memory.TUNING_MEMORY_SHARE` of this machine's memory, or more
   members than ``max_members``, runs as consecutive programs of whole configurations
   (``DIR/tuning-part-<k>``, ``DIR/extension-<round>-part-<k>``; ``programs`` records them).
   A member trains the same program from the same key whatever its companions
   (:func:`jaxauv.training.trainer.sweep_members`); only XLA's fusion of the batch differs, so
   its result agrees with the one-program run to float32 round-off, which a long run may
   amplify as any change of program does.
3. **Report**: the selected configuration retrained on the report seeds, evaluated on their
   keys, with the scripted and random controllers on the same keys. The tuning and report seeds
   are disjoint, and so are their evaluation keys (:func:`jaxauv.evaluation.metrics.evaluation_key` of the
   seed number).

``DIR/tuning.json`` holds ``protocol``, ``grid``, ``axes`` (each axis's values, grown ones
included), ``extensions`` (each round: the selection it grew from, the grown axes' new values,
the configurations it ran), ``axis_status`` (:data:`jaxauv.study.edge_rule.STATUSES`),
``scores`` (every configuration's per-seed accuracies, mean and 95% interval), ``selected``,
``tuning_seeds``, ``programs`` (each program's run directory and member count) and
``report_seeds``; the report's learning summary and a ``tuning`` summary
go to the summary directory (``results/summary``).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from jaxauv import training
from jaxauv.config import TUNABLE_KNOBS, SweepConfig, TrainConfig, budget, budget_of, reward_label
from jaxauv.evaluation.metrics import t_interval
from jaxauv.study import edge_rule, summary
from jaxauv.training import memory
from jaxauv.training import run_dir as results
from jaxauv.training.trainer import sweep_members

#: the stages of a tuning run (edge extensions, ``extension-<round>``, run between them)
STAGES = ("tuning", "report")


def load_grids() -> dict[str, Any]:
    """The grids file: ``{"grids": {algo: {name: [values]}}, "tuning_seeds", "report_seeds"}``."""
    text = resources.files("jaxauv").joinpath("data/tuning_grids.json").read_text()
    return json.loads(text)


def current_protocol() -> int:
    """The tuning protocol ``jaxauv tune`` runs (the grids file's ``protocol``)."""
    return int(load_grids()["protocol"])


def seeds_of(spec: Mapping[str, int]) -> list[int]:
    """The seed numbers of ``{"first", "count"}``."""
    return list(range(spec["first"], spec["first"] + spec["count"]))


def configurations(grid: Mapping[str, list[float]]) -> list[dict[str, float]]:
    """Every combination of a grid's values, in the order the sweep's members take them
    (the grid's names in file order, the last varying fastest)."""
    names = list(grid)
    return [dict(zip(names, values, strict=True))
            for values in itertools.product(*(grid[n] for n in names))]


def tuning_config(algo: str, scenario: str, current: bool, budget_name: str,
                  precision_weight: float | None = None, **overrides: Any) -> TrainConfig:
    """The tuning sweep's :class:`TrainConfig`: the budget of ``algo`` with the grid's values as
    sweep axes on the tuning seeds (``precision_weight``: the precision term's weight, ``None`` the budget's;
    ``overrides``: top-level fields, e.g. ``algo=`` for a layout)."""
    spec = load_grids()
    grid = spec["grids"][algo]
    knobs = tuple((name, tuple(values)) for name, values in grid.items()
                  if name not in ("lr", "tau"))
    unknown = [n for n, _ in knobs if n not in TUNABLE_KNOBS[algo]]
    if unknown:
        raise ValueError(f"the {algo} grid names {unknown}, not among its knobs "
                         f"{TUNABLE_KNOBS[algo]}")
    first = seeds_of(spec["tuning_seeds"])
    sweep = SweepConfig(seeds=len(first), seed=first[0], lr=tuple(grid.get("lr", ())),
                        tau=tuple(grid.get("tau", ())), knobs=knobs)
    top = {} if precision_weight is None else {"precision_weight": precision_weight}
    return budget(budget_name, algo=algo, scenario=scenario, current=current, sweep=sweep,
                  **top, **overrides).validate()


def extension_config(tuning: TrainConfig, points: list[dict[str, float]]) -> TrainConfig:
    """An edge extension's sweep: ``tuning``'s config with ``points`` as its configurations, on
    the same tuning seeds."""
    sweep = SweepConfig(seeds=tuning.sweep.seeds, seed=tuning.sweep.seed,
                        configurations=tuple(tuple(p.items()) for p in points))
    return dataclasses.replace(tuning, sweep=sweep).validate()


def valid_value(cfg: TrainConfig, name: str, value: float) -> bool:
    """Whether the field ``name`` of ``cfg``'s algorithm accepts ``value``."""
    try:
        dataclasses.replace(cfg.algo, **{name: value}).validate()
    except ValueError:
        return False
    return True


def report_config(tuning: TrainConfig, selected: Mapping[str, float]) -> TrainConfig:
    """The report sweep: ``tuning``'s config with the ``selected`` values as the algorithm's own
    and the report seeds."""
    seeds = seeds_of(load_grids()["report_seeds"])
    algo = dataclasses.replace(tuning.algo, **selected)
    return dataclasses.replace(tuning, algo=algo,
                               sweep=SweepConfig(seeds=len(seeds), seed=seeds[0])).validate()


def grid_groups(cfg: TrainConfig, max_members: int) -> list[TrainConfig]:
    """``cfg``'s sweep as programs of at most ``max_members`` members each: ``[cfg]`` where it
    fits, else consecutive runs of its configurations (in the members' order, every one on all
    of ``cfg``'s seeds; at least one configuration per program)."""
    if max_members < 1:
        raise ValueError(f"max_members must be >= 1, got {max_members}")
    if cfg.num_members <= max_members:
        return [cfg]
    members, _, _ = sweep_members(cfg)
    seeds = cfg.sweep.seeds
    points = [{name: float(f"{value:.6g}") for name, value in members.configuration(k).items()}
              for k in range(0, len(members), seeds)]
    per_program = max(1, max_members // seeds)
    return [extension_config(cfg, points[i:i + per_program])
            for i in range(0, len(points), per_program)]


def members_that_fit(cfg: TrainConfig, available: int | None = None) -> int:
    """How many of ``cfg``'s members one program may hold: those whose state takes at most
    :data:`jaxauv.training.memory.TUNING_MEMORY_SHARE` of ``available`` bytes (default: this
    machine's memory), at least one."""
    available = memory.physical_memory_bytes() if available is None else available
    per_member = memory.sweep_state_bytes(cfg) / cfg.num_members
    return max(1, int(memory.TUNING_MEMORY_SHARE * available // per_member))


def score_configurations(members, evaluation: Mapping[str, np.ndarray]
                         ) -> list[dict[str, Any]]:
    """Each configuration of a finished tuning sweep with its tuning seeds' accuracies (and
    distance errors), mean and 95% t-interval half-width, in the members' order."""
    groups: dict[tuple, list[int]] = {}
    for k in range(len(members)):
        groups.setdefault(tuple(members.configuration(k).items()), []).append(k)
    out = []
    for items, rows in groups.items():
        accuracy = np.asarray([evaluation["accuracy"][k] for k in rows], np.float64)
        error = np.asarray([evaluation["error"][k] for k in rows], np.float64)
        mean, half = t_interval(accuracy)
        out.append({"config": {k: float(f"{v:.6g}") for k, v in items},
                    "seeds": [int(members.seed[k]) for k in rows],
                    "accuracy": accuracy.tolist(), "distance_error_m": error.tolist(),
                    "mean": float(mean), "interval": float(half)})
    return out


def select(scores: list[dict[str, Any]]) -> dict[str, float]:
    """The configuration with the highest mean accuracy; ties go to the lower mean distance
    error (non-finite errors last), then to the earlier configuration."""
    def key(item):
        index, score = item
        errors = np.asarray(score["distance_error_m"], np.float64)
        error = float(np.mean(errors)) if np.isfinite(errors).all() else np.inf
        return (-score["mean"], error, index)

    return dict(min(enumerate(scores), key=key)[1]["config"])


def tune(algo: str, scenario: str, current: bool, budget_name: str, out: str | Path,
         precision_weight: float | None = None, summary_dir: str | Path | None = None,
         resume: bool = False, progress: bool = True, selected_from: str | Path | None = None,
         max_members: int | None = None, **overrides: Any) -> dict[str, Any]:
    """Tune ``algo`` on its grid, select on the tuning seeds, retrain and evaluate the selected
    configuration on the report seeds; write ``out/tuning.json`` (and, with ``summary_dir``,
    the report's learning summary and the tuning summary). Each stage's run directory is
    ``out/tuning`` and ``out/report``; ``resume`` continues them from their checkpoints (a
    finished stage is read back, not rerun).

    ``max_members`` caps the members of one program (default: as many as fit this machine's
    memory, :func:`members_that_fit`); a tuning or extension stage with more runs in parts.

    ``selected_from`` (the ``tuning.json`` of the same algorithm, reward and budget in another
    condition, e.g. 4v2 without current) skips the tuning stage: its selection is retrained on
    the report seeds of this condition. ``tuning.json`` then records where it was tuned
    (``tuned_on``) and only the report's learning summary is written."""
    out = Path(out)
    spec = load_grids()
    cfg = tuning_config(algo, scenario, current, budget_name, precision_weight, **overrides)
    stage_dirs = [out / "tuning"]
    if selected_from is None:
        source, stage_dirs = tune_on_grid(cfg, spec, out, resume, progress, max_members)
    else:
        source = load_selection(selected_from, cfg)
    report_members, report_evaluation = _run_stage(report_config(cfg, source["selected"]),
                                                   out / "report", resume, progress)
    record = {"algo": algo, "scenario": scenario, "current": current, "budget": budget_name,
              "reward": reward_label(cfg.precision_weight), **source,
              "report_seeds": [int(s) for s in report_members.seed],
              "report_accuracy": [float(v) for v in report_evaluation["accuracy"]]}
    out.mkdir(parents=True, exist_ok=True)
    (out / "tuning.json").write_text(json.dumps(record, indent=1) + "\n")
    if summary_dir is not None:
        tuned_on = record.get("tuned_on", {"scenario": scenario, "current": current})
        protocol = record.get("protocol")
        tuning_cell = summary.cell_name("tuning", algo, tuned_on["scenario"],
                                        tuned_on["current"], record["reward"], budget_name,
                                        summary.protocol_suffix(protocol))
        for cell in summary.learning_summaries(out / "report", label="tuned",
                                               tuning=tuning_cell, protocol=protocol):
            summary.write(cell, summary_dir)
        if selected_from is None:
            summary.write(summary.tuning_summary(record, stage_dirs), summary_dir)
    return record


def tune_on_grid(cfg: TrainConfig, spec: Mapping[str, Any], out: Path, resume: bool,
                 progress: bool, max_members: int | None = None
                 ) -> tuple[dict[str, Any], list[Path]]:
    """The tuning stage and its edge extensions: ``(the record's tuning fields, the stages' run
    directories)``; a stage of more than ``max_members`` members (default
    :func:`members_that_fit`) runs in parts (:func:`grid_groups`)."""
    grid = spec["grids"][cfg.algo.name]
    cap = members_that_fit(cfg) if max_members is None else max_members

    def scored(stage_cfg: TrainConfig, run_dir: Path) -> list[dict[str, Any]]:
        groups = grid_groups(stage_cfg, cap)
        dirs = [run_dir] if len(groups) == 1 else [
            run_dir.with_name(f"{run_dir.name}-part-{k + 1}") for k in range(len(groups))]
        run_dirs.extend(dirs)
        programs.extend({"run": d.name, "members": group.num_members}
                        for group, d in zip(groups, dirs, strict=True))
        return [score for group, d in zip(groups, dirs, strict=True)
                for score in score_configurations(*_run_stage(group, d, resume, progress))]

    run_dirs: list[Path] = []
    programs: list[dict[str, Any]] = []
    scores = scored(cfg, out / "tuning")
    axes = {name: [edge_rule.rounded(v) for v in values] for name, values in grid.items()}
    grown = dict.fromkeys(axes, 0)
    limit = spec["edge_rule"]["max_extensions"]

    def valid(name, value):
        return valid_value(cfg, name, value)

    rounds: list[dict[str, Any]] = []
    while True:
        selected = select(scores)
        new = edge_rule.extensions(axes, selected, grown, limit, valid)
        if not new:
            break
        added = edge_rule.points({name: selected[name] for name in axes}, new)
        scores += scored(extension_config(cfg, added), out / f"extension-{len(rounds) + 1}")
        for name, value in new.items():
            axes[name].append(value)
            grown[name] += 1
        rounds.append({"round": len(rounds) + 1, "from": selected, "grown": new,
                       "configurations": added})
    record = {"protocol": spec["protocol"], "grid": configurations(grid),
              "axes": {name: sorted(values) for name, values in axes.items()},
              "extensions": rounds,
              "axis_status": edge_rule.statuses(axes, selected, grown, limit, valid),
              "scores": scores, "selected": selected,
              "tuning_seeds": seeds_of(spec["tuning_seeds"]), "programs": programs}
    return record, run_dirs


def load_selection(path: str | Path, cfg: TrainConfig) -> dict[str, Any]:
    """The selection of a finished tuning (``path``: its ``tuning.json``, its directory, or its
    tuning summary, e.g. ``results/summary/tuning_dsbm_4v2_current-off_shaped_small.json``) for
    retraining under ``cfg``: ``grid``, ``scores``, ``selected``, ``tuning_seeds`` and
    ``tuned_on`` (the condition it was tuned in). Refused when the algorithm, reward or budget
    differ from ``cfg``'s, or when the selection was itself transferred."""
    path = Path(path)
    path = path / "tuning.json" if path.is_dir() else path
    if not path.exists():
        raise ValueError(f"{path} does not exist: run `jaxauv tune` in the condition to tune "
                         f"on first")
    record = json.loads(path.read_text())
    wanted = {"algo": cfg.algo.name, "reward": reward_label(cfg.precision_weight),
              "budget": budget_of(cfg)}
    differing = {k: record.get(k) for k, v in wanted.items() if record.get(k) != v}
    if differing:
        raise ValueError(f"{path} was tuned with {differing}, not {wanted}: a selection is "
                         f"retrained only for the same algorithm, reward and budget")
    if "tuned_on" in record:
        raise ValueError(f"{path} was itself retrained from {record['tuned_on']}: give the "
                         f"tuning.json of that condition")
    return {"tuned_on": {"scenario": record["scenario"], "current": record["current"]},
            **{k: record[k] for k in ("grid", "scores", "selected", "tuning_seeds")},
            **{k: record[k] for k in summary.OPTIONAL_TUNING_FIELDS if k in record}}


def _run_stage(cfg: TrainConfig, run_dir: Path, resume: bool, progress: bool
               ) -> tuple[Any, dict[str, np.ndarray]]:
    """``(members, evaluation)`` of one finished stage: read back if ``run_dir`` holds them,
    else trained (continued from its checkpoint with ``resume``)."""
    if (run_dir / "evaluation.json").exists():
        loaded = results.load_run(run_dir)
        if loaded.config != cfg:
            raise ValueError(f"{run_dir} holds a finished run of another config; remove it or "
                             f"choose another --out")
        return loaded.members, {k: np.asarray(v) for k, v in loaded.evaluation.items()}
    done = training.run(cfg, out=run_dir, resume=resume and (run_dir / "config.json").exists(),
                     progress=progress)
    return done.members, done.evaluation
