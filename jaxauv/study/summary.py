"""Results as data: one small JSON file per measured cell, the source of every number in the docs.

A *summary* records what a command measured and how: its ``kind`` (:data:`KINDS`), the
``command`` that made it, the ``commit``, the ``machine``, the ``date``, the ``wall_seconds``
and the ``peak_rss_bytes`` of the run (of the process where it cannot restart: see
:func:`jaxauv.training.provenance.reset_peak_rss`), the cell's coordinates (``algo``, ``scenario``,
``current``, ``reward``, ``budget``, ``layout``, ``config``) and its values, per seed.

* ``learning``: ``seeds`` and, one value per seed, ``accuracy`` (steady-state tracking
  accuracy, 0-1), ``distance_error_m`` (mean ``|d - 80 m|`` over the steady-state window) and
  ``arrival_step`` (mean first step within 100 m), where measured ``hold_accuracy`` (the
  accuracy after each AUV's own arrival) and ``curve`` (the learning curve,
  :func:`curve_values`); ``scripted`` and ``random`` hold the same fields for the reference
  policies on the same keys (:func:`learning_summaries`).
* ``resilience``: per (link loss, failed AUVs) setting, per-seed values of the learned policy
  and the scripted controller (:func:`resilience_summary`).
* ``benchmark``: rows of measured throughputs, each value a list of repeats
  (:func:`benchmark_summary`).
* ``tuning``: a grid of configurations, each with its per-seed scores on the tuning seeds, the
  selected one and the (disjoint) report seeds (:func:`tuning_summary`).
* ``time_to_accuracy``: per seed, the transitions and training seconds at which the greedy
  policy's learning curve first reaches 95% of the scripted controller's window accuracy on the
  same episodes and holds it at the next point (``null``: never), with the curve and the recipe
  (:func:`time_to_accuracy_summary`).
* ``reward``: what each reward optimises: per (held distance, reward) row the per-seed return,
  accuracy and distance of a controller told to hold that distance
  (``experiments/reward_optimum.py``).
* ``statistics``: the comparison's IQM, probabilities of improvement, performance profiles and
  learning curves with their bootstrap intervals, per task, and the digest of the export they
  were computed from (:mod:`jaxauv.study.marl_stats`).

Summaries live in ``results/summary/<name>.json`` (committed); ``make docs``
(:mod:`jaxauv.study.docs`) generates the results pages from them, with the 95% intervals computed from
the per-seed values. Missing values (an AUV that never arrives) are ``null``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jaxauv.config import (
    FLAT_CRITICS,
    REWARDS,
    TrainConfig,
    budget,
    budget_of,
    reward_label,
)
from jaxauv.evaluation.curves import Curve
from jaxauv.training.provenance import provenance

#: the kinds of summary
KINDS = ("learning", "resilience", "benchmark", "tuning", "reward", "time_to_accuracy",
         "statistics")
#: where summaries are committed, relative to the repository root
SUMMARY_DIR = Path("results") / "summary"
#: the fields every summary holds
COMMON_FIELDS = ("kind", "name", "command", "commit", "machine", "date", "wall_seconds",
                 "peak_rss_bytes")
#: the coordinates of a learning (and resilience) cell
COORDINATES = ("algo", "scenario", "current", "reward", "budget", "layout", "config")
#: the per-seed values of one policy in a learning cell
POLICY_FIELDS = ("seeds", "accuracy", "distance_error_m", "arrival_step")
#: per-seed values a policy carries where its run measured them (cells written before the hold
#: accuracy was recorded lack it): the accuracy after each AUV's own arrival
OPTIONAL_POLICY_FIELDS = ("hold_accuracy",)
#: what a time-to-accuracy summary holds besides its coordinates
TIME_TO_ACCURACY_FIELDS = ("seeds", "fraction", "threshold", "transitions", "seconds",
                           "curve", "recipe")
#: what a tuning summary holds besides its coordinates
TUNING_FIELDS = ("grid", "scores", "selected", "tuning_seeds", "report_seeds")
#: what a tuning under protocol 2 adds (:mod:`jaxauv.study.tune`); older cells lack them
OPTIONAL_TUNING_FIELDS = ("protocol", "axes", "extensions", "axis_status", "programs")
#: the reference policies every learning cell carries beside the learned one
REFERENCES = ("scripted", "random")
#: the rewards a cell is trained under: the shaped one and the paper's (``--precision 0``)
#: the conditions of the fair comparison's table, ``(scenario, current, reward)``: 4v2 and
#: 12v4, with and without current, under both rewards (``experiments/comparison.py`` runs them)
COMPARISON_CONDITIONS = tuple((scenario, current, reward) for scenario in ("4v2", "12v4")
                              for current in (False, True) for reward in REWARDS)


# ------------------------------------------------------------------------------ provenance
# ------------------------------------------------------------------------------ coordinates
def layout_of(cfg: TrainConfig) -> dict[str, Any]:
    """Parameter sharing, the centralised critic's input, for a flat critic
    (:data:`jaxauv.config.FLAT_CRITICS`) how it reads the other AUVs (``critic_encoder``;
    ``None`` for the algorithms whose critic defines it) and, for DSBM, what ranks the best AUV
    (``best_auv``; cells without it ran ``"previous"``, see :func:`jaxauv.study.cells.best_auv_of`)."""
    algo = cfg.algo
    return {"share_actor": bool(algo.share_actor or algo.on_policy),
            "share_critic": bool(algo.share_critic or algo.on_policy),
            "critic_state": algo.critic_state,
            "critic_encoder": algo.critic_encoder if algo.name in FLAT_CRITICS else None,
            **({"best_auv": algo.best_auv} if algo.name == "dsbm" else {})}


def update_cost(cfg: TrainConfig) -> dict[str, int]:
    """What one gradient update of ``cfg``'s algorithm spends: ``critic_steps`` (critic
    optimiser steps) and ``samples`` (transitions drawn). DSBM's update steps on D1 and on
    D2, its top half (with ``resample``; MADDPG too with it as an ablation); MAPPO's is one PPO update (epochs x minibatches over
    the rollout); the other algorithms take one critic step on one batch (MATD3's twins share
    one optimiser step)."""
    algo = cfg.algo
    if algo.on_policy:
        return {"critic_steps": algo.ppo_epochs * algo.num_minibatches,
                "samples": algo.ppo_epochs * cfg.update_every * cfg.num_envs}
    if algo.name in ("dsbm", "maddpg") and algo.resample:
        return {"critic_steps": 2, "samples": algo.batch_size + algo.batch_size // 2}
    return {"critic_steps": 1, "samples": algo.batch_size}


def config_of(cfg: TrainConfig, configuration: Mapping[str, float]) -> dict[str, Any]:
    """The member's hyperparameters (``configuration``: lr, tau and any swept knobs), and every
    field where ``cfg`` departs from its budget's defaults for its algorithm (top-level and
    ``algo.`` fields; ``sweep`` left out)."""
    # the members' values are float32 leaves: record them as the decimals they were given as
    out: dict[str, Any] = {k: float(f"{float(v):.6g}") for k, v in configuration.items()}
    name = budget_of(cfg)
    if name == "custom":
        return out
    base = budget(name, algo=cfg.algo.name, scenario=cfg.scenario, current=cfg.current)
    for f in dataclasses.fields(TrainConfig):
        if f.name in ("sweep", "algo", "hsarl", "scenario", "current"):
            continue
        if getattr(cfg, f.name) != getattr(base, f.name):
            out[f.name] = _plain(getattr(cfg, f.name))
    for f in dataclasses.fields(type(cfg.algo)):
        if f.name not in out and getattr(cfg.algo, f.name) != getattr(base.algo, f.name):
            out[f"algo.{f.name}"] = _plain(getattr(cfg.algo, f.name))
    if cfg.hsarl != base.hsarl:
        out["hsarl"] = _plain(dataclasses.asdict(cfg.hsarl))
    return out


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def condition_name(algo: str, scenario: str, current: bool, reward: str, budget_name: str) -> str:
    """An algorithm in a condition, as run directories and cells name it, e.g.
    ``dsbm_4v2_current-off_shaped_small``."""
    return "_".join([algo, scenario, f"current-{'on' if current else 'off'}", reward, budget_name])


def protocol_suffix(protocol: int | None) -> str:
    """The name part that sets a cell of tuning protocol ``protocol`` apart: none for the first
    protocol (and cells without one), ``protocol-<n>`` after it."""
    return f"protocol-{protocol}" if protocol and protocol > 1 else ""


def with_protocol(name: str, protocol: int | None) -> str:
    """``name`` with :func:`protocol_suffix` appended (a run directory's or a cell's)."""
    return "_".join(p for p in (name, protocol_suffix(protocol)) if p)


def protocol_of(cell: Mapping[str, Any]) -> int:
    """The tuning protocol a cell was selected under (1 for cells recorded before protocols had
    numbers)."""
    return int(cell.get("protocol") or 1)


def cell_name(kind: str, algo: str, scenario: str, current: bool, reward: str, budget_name: str,
              suffix: str = "") -> str:
    """The file name (without ``.json``) of a cell, e.g.
    ``learning_dsbm_4v2_current-off_shaped_small``."""
    return (f"{kind}_{condition_name(algo, scenario, current, reward, budget_name)}"
            + (f"_{suffix}" if suffix else ""))


# ------------------------------------------------------------------------------ values
def _values(values: Sequence[float]) -> list[float | None]:
    return [None if v is None or not math.isfinite(float(v)) else float(v) for v in values]


def policy_values(seeds: Sequence[int], accuracy: Sequence[float],
                  distance_error_m: Sequence[float], arrival_step: Sequence[float],
                  hold_accuracy: Sequence[float] | None = None) -> dict[str, list]:
    """One policy's per-seed values, checked to have one value per seed."""
    out = {"seeds": [int(s) for s in seeds], "accuracy": _values(accuracy),
           "distance_error_m": _values(distance_error_m), "arrival_step": _values(arrival_step)}
    if hold_accuracy is not None:
        out["hold_accuracy"] = _values(hold_accuracy)
    for name in [*POLICY_FIELDS[1:], *(f for f in OPTIONAL_POLICY_FIELDS if f in out)]:
        if len(out[name]) != len(out["seeds"]):
            raise ValueError(f"{name} has {len(out[name])} values for {len(out['seeds'])} seeds")
    return out


def learning_summaries(run_dir: str | Path, label: str = "", tuning: str | None = None,
                       protocol: int | None = None) -> list[dict[str, Any]]:
    """The learning summaries of a finished run directory, one per configuration of its sweep
    (lr, tau and swept knobs).

    Read from the run's own files: ``config.json``, ``metrics.npz`` (the members' seeds, lr,
    tau and ``knob_*`` columns), ``evaluation.json`` (the trainer's final evaluation of the learned, scripted and
    random policies on the same keys) and ``provenance.json`` (command, commit, machine, date,
    wall time, peak memory of the run; ``None`` fields where it is missing; a
    resumed process adds ``resumed_at_chunk`` and ``chunks``: its wall time and memory cover
    the chunks from there on).
    ``label`` is appended to the names (e.g. an ablation). ``tuning``: the name of the tuning
    cell whose selection the run retrained (:func:`jaxauv.study.tune.tune`), kept in the summary.
    ``protocol``: the tuning protocol of that selection, recorded (and, after the first, named:
    :func:`protocol_suffix`).
    """
    run_dir = Path(run_dir)
    if not (run_dir / "evaluation.json").exists():
        raise ValueError(f"{run_dir} has no evaluation.json: the run has not finished")
    cfg = TrainConfig.from_dict(json.loads((run_dir / "config.json").read_text()))
    evaluation = json.loads((run_dir / "evaluation.json").read_text())
    with np.load(run_dir / "metrics.npz") as data:
        seeds = data["seed"]
        columns = {"lr": data["lr"], "tau": data["tau"],
                   **{k[len("knob_"):]: data[k] for k in data.files if k.startswith("knob_")}}
    prov_path = run_dir / "provenance.json"
    prov = json.loads(prov_path.read_text()) if prov_path.exists() else \
        {name: None for name in COMMON_FIELDS[2:]}
    swept = ["lr", "tau", *cfg.sweep.swept_knobs]
    groups: dict[tuple[float, ...], list[int]] = {}
    for member in range(len(seeds)):
        groups.setdefault(tuple(float(columns[k][member]) for k in columns), []).append(member)
    reward, budget_name = reward_label(cfg.precision_weight), budget_of(cfg)
    curve = Curve.read(run_dir)
    out = []
    for values, members in groups.items():
        configuration = dict(zip(columns, values, strict=True))
        tag = "_".join(f"{k}{configuration[k]:g}" for k in swept if k in configuration)
        suffix = "_".join(p for p in (protocol_suffix(protocol), label,
                                      tag if len(groups) > 1 else "") if p)
        cell = {"kind": "learning",
                "name": cell_name("learning", cfg.algo.name, cfg.scenario, cfg.current, reward,
                                  budget_name, suffix),
                **{k: prov.get(k) for k in COMMON_FIELDS[2:]},
                "algo": cfg.algo.name, "scenario": cfg.scenario, "current": cfg.current,
                "reward": reward, "budget": budget_name, "layout": layout_of(cfg),
                "config": config_of(cfg, configuration), "update": update_cost(cfg),
                "eval_episodes": cfg.eval_envs,
                "episode_length": cfg.episode_length,
                **({"resumed_at_chunk": prov["resumed_at_chunk"], "chunks": prov["chunks"]}
                   if prov.get("resumed_at_chunk") else {}),
                **({} if tuning is None else {"tuning": tuning}),
                **({"protocol": protocol} if protocol_suffix(protocol) else {})}
        for prefix, name in (("", None), ("scripted_", "scripted"), ("random_", "random")):
            hold = evaluation.get(prefix + "hold_accuracy")
            values = policy_values(seeds[members],
                                   [evaluation[prefix + "accuracy"][m] for m in members],
                                   [evaluation[prefix + "error"][m] for m in members],
                                   [evaluation[prefix + "arrival"][m] for m in members],
                                   None if hold is None else [hold[m] for m in members])
            if name is None:
                cell.update(values)
            else:
                cell[name] = values
        if curve is not None and curve.scripted:
            cell["curve"] = curve_values(curve, members)
        out.append(validate(cell))
    return out


def curve_values(curve: Curve, members: Sequence[int]) -> dict[str, Any]:
    """The learning curve of ``members`` as a summary records it: the points' ``transitions``,
    ``updates`` and ``seconds`` (shared by the sweep), per seed the ``accuracy``,
    ``hold_accuracy``, ``arrival_step`` and ``distance_error_m`` at every point, and the scripted
    controller's ``scripted_accuracy`` on the curve's episodes."""
    names = {"accuracy": "accuracy", "hold_accuracy": "hold_accuracy",
             "arrival": "arrival_step", "error": "distance_error_m"}
    return {"episodes": curve.episodes,
            "transitions": [int(v) for v in curve.transitions],
            "updates": [int(v) for v in curve.updates],
            "seconds": _values(curve.seconds), "eval_seconds": _values(curve.eval_seconds),
            "compile_seconds": _values([curve.compile_seconds])[0],
            **{label: [_values(curve.scores[name][m]) for m in members]
               for name, label in names.items()},
            "scripted_accuracy": _values(curve.scripted["accuracy"][list(members)])}


def recipe_of(cfg: TrainConfig) -> dict[str, Any]:
    """The recipe fields that set a run's wall time per unit of learning: data
    (``num_envs``, ``total_steps``, transitions), updates (``update_every``,
    ``updates_per_iter``, their count, the update-to-data ratio) and their size
    (``batch_size``, ``hidden``)."""
    from jaxauv.evaluation.curves import updates_done

    transitions = cfg.total_steps * cfg.num_envs
    updates = updates_done(cfg, cfg.num_iterations)
    # on-policy: every transition is used once per epoch; off-policy: batches drawn / data
    ratio = cfg.algo.ppo_epochs if cfg.algo.on_policy else \
        updates * update_cost(cfg)["samples"] / transitions
    return {"num_envs": cfg.num_envs, "total_steps": cfg.total_steps,
            "update_every": cfg.update_every, "updates_per_iter": cfg.updates_per_iter,
            "batch_size": cfg.algo.batch_size, "hidden": cfg.algo.hidden,
            "transitions": transitions, "updates": updates,
            "update_to_data": round(ratio, 4)}


def time_to_accuracy_summary(cell: Mapping[str, Any], recipe: Mapping[str, Any],
                             fraction: float | None = None) -> dict[str, Any]:
    """The ``time_to_accuracy`` summary of a learning cell with a ``curve``
    (:func:`jaxauv.evaluation.curves.time_to_accuracy`): per seed the threshold (``fraction`` of the
    scripted controller's window accuracy on the curve's episodes) and the transitions and
    training seconds where the greedy policy first reaches it and holds it at the next point
    (``null``: never), with the curve and the ``recipe`` beside them (for a jaxauv run
    :func:`recipe_of` its config; a peer's run describes its own).

    ``cell`` needs the common fields and coordinates, ``name`` (``learning_...``; the summary
    is named ``time_to_accuracy_...``), ``seeds``, ``accuracy``, ``scripted.accuracy``,
    ``curve`` (:func:`curve_values`) and, where measured, ``hold_accuracy``."""
    from jaxauv.evaluation.curves import TARGET_FRACTION, json_array, time_to_accuracy

    fraction = TARGET_FRACTION if fraction is None else fraction
    curve = cell.get("curve")
    if curve is None:
        raise ValueError(f"learning cell {cell.get('name')!r} has no curve: it was recorded "
                         f"with curve_envs=0 or before curves were recorded")
    reached = time_to_accuracy(json_array(curve["accuracy"]),
                               json_array(curve["scripted_accuracy"]),
                               json_array(curve["transitions"]), json_array(curve["seconds"]),
                               fraction)
    out = {**{k: cell[k] for k in (*COMMON_FIELDS, *COORDINATES)}, "kind": "time_to_accuracy",
           "name": "time_to_accuracy" + cell["name"][len("learning"):],
           "seeds": list(cell["seeds"]), "fraction": fraction,
           "threshold": _values(reached["threshold"]),
           "transitions": _values(reached["transitions"]), "seconds": _values(reached["seconds"]),
           "final_accuracy": list(cell["accuracy"]),
           "final_hold_accuracy": list(cell.get("hold_accuracy", [None] * len(cell["seeds"]))),
           "scripted_accuracy": list(cell["scripted"]["accuracy"]),
           "curve": curve, "recipe": dict(recipe)}
    return validate(out)


def tuning_summary(record: Mapping[str, Any], run_dirs: Sequence[str | Path]) -> dict[str, Any]:
    """The tuning summary of :func:`jaxauv.study.tune.tune`'s ``record`` (``tuning.json``), with the
    coordinates of the tuning sweep (the first of ``run_dirs``) and the provenance of all its
    stages (the tuning sweep and its edge extensions: wall seconds summed, the highest peak
    memory): ``grid``, ``scores`` (per configuration the tuning seeds' per-seed accuracies),
    ``selected``, ``tuning_seeds``, ``report_seeds`` and, under tuning protocol 2,
    :data:`OPTIONAL_TUNING_FIELDS`."""
    run_dirs = [Path(d) for d in run_dirs]
    cfg = TrainConfig.from_dict(json.loads((run_dirs[0] / "config.json").read_text()))
    provs = [json.loads((d / "provenance.json").read_text()) if (d / "provenance.json").exists()
             else {name: None for name in COMMON_FIELDS[2:]} for d in run_dirs]
    prov = dict(provs[0])
    for name, combine in (("wall_seconds", lambda v: round(sum(v), 1)), ("peak_rss_bytes", max)):
        values = [p.get(name) for p in provs]
        prov[name] = None if None in values else combine(values)
    reward, budget_name = reward_label(cfg.precision_weight), budget_of(cfg)
    cell = {"kind": "tuning",
            "name": cell_name("tuning", cfg.algo.name, cfg.scenario, cfg.current, reward,
                              budget_name, protocol_suffix(record.get("protocol"))),
            **{k: prov.get(k) for k in COMMON_FIELDS[2:]},
            "algo": cfg.algo.name, "scenario": cfg.scenario, "current": cfg.current,
            "reward": reward, "budget": budget_name, "layout": layout_of(cfg),
            "config": config_of(cfg, {}), "update": update_cost(cfg),
            **{k: record[k] for k in TUNING_FIELDS},
            **{k: record[k] for k in OPTIONAL_TUNING_FIELDS if k in record}}
    return validate(cell)


def resilience_summary(result: Mapping[str, Any], cfg: TrainConfig, seeds: Sequence[int],
                       command: str, wall_seconds: float | None) -> dict[str, Any]:
    """The resilience summary of :func:`jaxauv.study.resilience.resilience_run`'s result: per
    setting, the per-seed ``accuracy`` and ``tracked`` values of the learned policy and the
    scripted controller."""
    reward, budget_name = reward_label(cfg.precision_weight), budget_of(cfg)
    suffix = ("hsarl_" + result["critic_scope"]) if result["trained_under_hsarl"] else "plain"
    settings = []
    for setting in result["settings"]:
        entry: dict[str, Any] = {"link_loss": setting["link_loss"],
                                 "failures": setting["failures"]}
        for policy in ("learned", "scripted"):
            entry[policy] = {"seeds": [int(s) for s in seeds],
                             **{score: _values([math.nan if v is None else v for v in
                                                setting[policy][score]["members"]])
                                for score in ("accuracy", "tracked")}}
        settings.append(entry)
    # the first configuration of the sweep (resilience runs evaluate one)
    first = {"lr": (cfg.sweep.lr or (cfg.algo.lr,))[0], "tau": (cfg.sweep.tau or (cfg.algo.tau,))[0],
             **{name: values[0] for name, values in cfg.sweep.knobs}}
    cell = {"kind": "resilience",
            "name": cell_name("resilience", cfg.algo.name, cfg.scenario, cfg.current, reward,
                              budget_name, suffix),
            **provenance(command, wall_seconds),
            "algo": cfg.algo.name, "scenario": cfg.scenario, "current": cfg.current,
            "reward": reward, "budget": budget_name, "layout": layout_of(cfg),
            "config": config_of(cfg, first),
            "trained_under_hsarl": bool(result["trained_under_hsarl"]),
            "critic_scope": result["critic_scope"], "eval_episodes": result["num_envs"],
            "settings": settings}
    return validate(cell)


def benchmark_summary(name: str, command: str, wall_seconds: float | None,
                      rows: Sequence[Mapping[str, Any]], metric: str, unit: str,
                      **coordinates: Any) -> dict[str, Any]:
    """A benchmark summary: ``rows``, each a dict of its coordinates (e.g. ``scenario``,
    ``batch``) and ``values`` (the measured ``metric`` in ``unit`` of every repeat)."""
    cell = {"kind": "benchmark", "name": name, **provenance(command, wall_seconds),
            "metric": metric, "unit": unit, **coordinates,
            "rows": [{**row, "values": _values(row["values"])} for row in rows]}
    return validate(cell)


# ------------------------------------------------------------------------------ files
def validate(cell: Mapping[str, Any]) -> dict[str, Any]:
    """Check that ``cell`` holds the fields of its kind; return it as a dict."""
    cell = dict(cell)
    missing = [f for f in COMMON_FIELDS if f not in cell]
    if cell.get("kind") not in KINDS:
        raise ValueError(f"summary kind={cell.get('kind')!r} is invalid: must be one of {KINDS}")
    if cell["kind"] in ("learning", "resilience", "tuning"):
        missing += [f for f in COORDINATES if f not in cell]
    if cell["kind"] == "tuning":
        missing += [f for f in TUNING_FIELDS if f not in cell]
        if "tuning_seeds" in cell and set(cell["tuning_seeds"]) & set(cell.get("report_seeds", [])):
            raise ValueError(f"summary {cell.get('name')}: tuning and report seeds overlap")
    if cell["kind"] == "learning":
        missing += [f for f in POLICY_FIELDS if f not in cell]
        for ref in REFERENCES:
            missing += [f"{ref}.{f}" for f in POLICY_FIELDS if f not in cell.get(ref, {})]
        for ref in REFERENCES:
            if ref in cell and cell[ref].get("seeds") != cell.get("seeds"):
                raise ValueError(f"summary {cell.get('name')}: the {ref} row is not on the "
                                 f"learned policy's seeds")
    if cell["kind"] == "resilience":
        missing += [] if "settings" in cell else ["settings"]
    if cell["kind"] == "benchmark":
        missing += [f for f in ("metric", "unit", "rows") if f not in cell]
    if cell["kind"] == "time_to_accuracy":
        missing += [f for f in (*COORDINATES, *TIME_TO_ACCURACY_FIELDS) if f not in cell]
    if cell["kind"] == "reward":
        missing += [f for f in ("scenario", "rewards", "rows") if f not in cell]
    if cell["kind"] == "statistics":
        missing += [f for f in ("inputs", "reps", "seed", "tasks") if f not in cell]
    if missing:
        raise ValueError(f"summary {cell.get('name')!r} lacks {', '.join(missing)}")
    return cell


#: the committed summaries of this checkout (what ``make docs`` reads)
COMMITTED_DIR = Path(__file__).resolve().parents[2] / SUMMARY_DIR


def write(cell: Mapping[str, Any], directory: str | Path = SUMMARY_DIR) -> Path:
    """Write ``cell`` (validated) to ``directory/<name>.json``; return the path. A smoke-budget
    cell (a pipeline check, every accuracy 0) is refused in the checkout's committed
    ``results/summary``."""
    cell = validate(cell)
    if cell.get("budget") == "smoke" and Path(directory).resolve() == COMMITTED_DIR:
        raise ValueError(f"{cell['name']} is a smoke-budget cell: it is not recorded in "
                         f"{COMMITTED_DIR} (the committed data); write it elsewhere "
                         f"(--summary-dir)")
    path = Path(directory) / f"{cell['name']}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(cell, indent=1, allow_nan=False) + "\n")
    return path


def load_all(directory: str | Path = SUMMARY_DIR) -> list[dict[str, Any]]:
    """Every summary in ``directory``, validated, in file-name order."""
    return [validate(json.loads(p.read_text())) for p in sorted(Path(directory).glob("*.json"))]
