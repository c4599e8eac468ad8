"""The fair comparison's page (``docs/comparison.md``): the tuned cells paired with their tuning,
the reward and ablation sections, their figures and the conditions not run yet."""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jaxauv.config import (
    PRECISION_WEIGHT,
    SMOKE_NOTE,
)
from jaxauv.study import export, summary
from jaxauv.study.ablations import ENCODER_ABLATIONS
from jaxauv.study.cells import (
    ablation_base,
    ablation_of,
    algo_label,
    best_auv_of,
    config_text,
    group_key,
    hold_text,
    layout_text,
    mean_of,
)
from jaxauv.study.community_page import community_section, current_statistics
from jaxauv.study.markdown import (
    GENERATED,
    LABELS,
    condition,
    interval,
)
from jaxauv.study.markdown import provenance as _provenance
from jaxauv.study.markdown import table as _table
from jaxauv.study.ranking import (
    GAP_BASE,
    RANKING_NOTE,
    clear_leads,
    gap_reading,
    paired_change,
    ranking,
)


def tuned_pairs(cells: Sequence[Mapping[str, Any]]) -> dict[tuple, list[tuple[dict, dict]]]:
    """``condition key -> [(tuning cell, its report's learning cell), ...]``: every algorithm
    tuned by ``jaxauv tune`` whose report has been summarised, grouped by the report's
    condition. A report names its tuning cell (``tuning``; one retrained in another condition
    names that condition's); older reports without the name pair by their coordinates and
    tuning protocol."""
    def coords(cell: Mapping[str, Any]) -> tuple:
        return (*(cell[k] for k in ("algo", "scenario", "current", "reward", "budget")),
                summary.protocol_of(cell))

    tunings = {c["name"]: c for c in cells if c["kind"] == "tuning"}
    by_coords = {coords(c): c for c in tunings.values()}
    groups: dict[tuple, list] = {}
    for report in cells:
        if report["kind"] != "learning" or not report["name"].endswith("_tuned"):
            continue
        tuning = tunings.get(report.get("tuning", ""), by_coords.get(coords(report)))
        if tuning is not None:
            groups.setdefault(group_key(report), []).append((tuning, report))
    return {k: sorted(v, key=lambda pair: -mean_of(pair[1]["accuracy"]))
            for k, v in sorted(groups.items())}


def tuned_elsewhere(pairs: Sequence[tuple[Mapping, Mapping]]) -> bool:
    """Whether the reports of ``pairs`` retrain selections tuned in another condition."""
    return any(group_key(t) != group_key(r) for t, r in pairs)


def round_of(tuning: Mapping[str, Any], config: Mapping[str, float]) -> str:
    """Which round of a protocol-2 tuning ran ``config``: ``grid`` or ``extension <n>``."""
    for extension in tuning.get("extensions", []):
        if any(all(config.get(k) == v for k, v in point.items())
               for point in extension["configurations"]):
            return f"extension {extension['round']}"
    return "grid"


def update_text(cell: Mapping[str, Any]) -> str:
    cost = cell.get("update")
    return "-" if not cost else f"{cost['critic_steps']} / {cost['samples']}"


def comparison_section(pairs: Sequence[tuple[Mapping, Mapping]], base: str,
                       compared: Sequence[str] = (),
                       encoders: Sequence[Mapping[str, Any]] = ()) -> list[str]:
    """One condition of the fair comparison: the tuned algorithms on the report seeds beside the
    references (and the ``encoders``, the flat critics' mean-field-encoder rows of this
    condition, labelled), the ranking, then every grid's scores on the tuning seeds. Algorithms
    of ``compared`` without a report in this condition are named as not run."""
    first = pairs[0][1]
    present = {r["algo"] for _, r in pairs}
    missing = [LABELS.get(a, a) for a in compared if a not in present]
    header = ["policy", "accuracy %", "hold %", r"\|d - 80 m\| (m)", "arrival step",
              "critic steps / samples per update", "layout", "selected configuration"]
    rows = [[label, interval(r["accuracy"], 100), hold_text(r),
             interval(r["distance_error_m"]), interval(r["arrival_step"], fmt=".0f"),
             update_text(r), layout_text(r["layout"], best_auv_of(r)),
             config_text(config, r["algo"])]
            for label, r, config in [
                *((LABELS.get(r["algo"], r["algo"]), r, t["selected"]) for t, r in pairs),
                *((algo_label(c), c, c["config"]) for c in encoders)]]
    seeds = [r["seeds"] for _, r in pairs]
    same = all(s == seeds[0] for s in seeds)
    for ref in summary.REFERENCES:
        values = first[ref]
        rows.append([LABELS[ref] + ("" if same else f" (seeds of {LABELS[first['algo']]})"),
                     interval(values["accuracy"], 100), hold_text(values),
                     interval(values["distance_error_m"]),
                     interval(values["arrival_step"], fmt=".0f"), "-", "-", "-"])
    reports = [r for _, r in pairs]
    ranked = ranking(reports, lambda r: LABELS.get(r["algo"], r["algo"]))
    leads_text = clear_leads(reports, lambda r: LABELS.get(r["algo"], r["algo"]))
    tuning_seeds = sorted({s for t, _ in pairs for s in t["tuning_seeds"]})
    sources = sorted({condition(t) for t, _ in pairs})
    lines = [f"## {condition(first)}", ""]
    if first["budget"] == "smoke":
        lines += [f"**{SMOKE_NOTE}**", ""]
    if tuned_elsewhere(pairs):
        where = (f"every algorithm's configuration as selected in {' / '.join(sources)} "
                 f"(tuning seeds {tuning_seeds}; its grid's scores are in that section), "
                 f"retrained here")
    else:
        where = f"every algorithm selected on tuning seeds {tuning_seeds}"
    lines += [f"Report seeds {seeds[0]} (the references on the same keys); {where}.", "",
              f"![the tuned algorithms' accuracy beside the references](figures/"
              f"{comparison_figure_name(first)})", ""]
    lines += _table(header, rows)
    lines += ["", f"Ranking by mean steady-state accuracy (%) on the report seeds, as measured: "
                  f"{ranked}. {RANKING_NOTE} {leads_text}."]
    if encoders:
        lines += ["", "The mean-field-encoder rows train a flat-critic baseline's own selection "
                      "with `--critic-encoder mean_field` (not tuned again), so they are not "
                      "ranked here; the community's statistics below include them."]
    if missing:
        lines += ["", f"Not run in this condition yet, so not ranked: {', '.join(missing)} "
                      f"(`make comparison` runs the comparison's cells in order)."]
    if not tuned_elsewhere(pairs):
        ruled = [t for t, _ in pairs if "axis_status" in t]
        lines += ["", "Tuning: every configuration's steady-state accuracy on the tuning seeds "
                      "(mean ± 95% t-interval), the selected one marked"
                  + ("; the round that ran it (the grid, or an edge extension)" if ruled else "")
                  + ":", ""]
        grid_rows = [[LABELS.get(t["algo"], t["algo"]), config_text(score["config"], t["algo"]),
                      *([round_of(t, score["config"])] if ruled else []),
                      interval(score["accuracy"], 100),
                      "selected" if score["config"] == t["selected"] else ""]
                     for t, _ in pairs for score in t["scores"]]
        lines += _table(["algorithm", "configuration", *(["round"] if ruled else []),
                         "tuning accuracy %", ""], grid_rows)
        if ruled:
            lines += ["", "Where each selected value lies on its axis once the edge rule "
                          "has run (interior; at the rule's limit; at the field's bound): "
                      + "; ".join(f"{LABELS.get(t['algo'], t['algo'])} "
                                  + ", ".join(f"{name} {status}"
                                              for name, status in t["axis_status"].items())
                                  for t in ruled) + "."]
    lines += ["", "Data:", *(_provenance(c, base) for pair in pairs for c in pair), ""]
    return lines


#: the 1-2-5 series the precision weight is rounded down to
PRECISION_LADDER = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)


def reward_section(cell: Mapping[str, Any], base: str) -> list[str]:
    """What each reward optimises: the returns of a controller holding each distance."""
    names = list(cell["rewards"])
    holds = sorted({row["hold_m"] for row in cell["rows"]})
    by = {(row["hold_m"], row["reward"]): row for row in cell["rows"]}
    rows = [[f"{hold:g}"] + [interval(by[(hold, name)]["return"]) for name in names]
            + [interval(by[(hold, names[0])]["accuracy"], 100),
               interval(by[(hold, names[0])]["median_distance_m"])] for hold in holds]
    best = {name: max(holds, key=lambda h, n=name: mean_of(by[(h, n)]["return"]))
            for name in names}
    weights = "; ".join(f"{name}: precision weight {w['precision_weight']:g}, reshaping "
                        f"{w['reshape_weight']:g}" for name, w in cell["rewards"].items())
    seeds = cell["rows"][0]["seeds"]
    lines = [f"## What each reward optimises ({cell['scenario']}, current "
             f"{'on' if cell['current'] else 'off'})", "",
             f"The scripted controller told to hold each distance, scored under each reward "
             f"({weights}), on the evaluation keys of seeds {seeds[0]}-{seeds[-1]} "
             f"({cell['episodes']} episodes each). Return per AUV per episode; accuracy and "
             f"median distance over the second half of each episode (the same under every "
             f"reward: the controller does not read it).", ""]
    lines += _table(["held distance (m)", *(f"return, {n} reward" for n in names),
                     "accuracy %", "median distance (m)"], rows)
    reference = 80.0 if 80.0 in holds else holds[len(holds) // 2]
    paired = [[f"{hold:g}"] + [interval(np.subtract(by[(hold, n)]["return"],
                                                    by[(reference, n)]["return"]))
                               for n in names] for hold in holds if hold != reference]
    lines += ["", f"The same returns minus those of the {reference:g} m hold on the same keys "
                  f"(paired per seed, mean ± 95% t-interval):", ""]
    lines += _table(["held distance (m)", *(f"{n} reward" for n in names)], paired)
    lines += ["", "The return is highest at: " + ", ".join(
        f"{best[n]:g} m under the {n} reward" for n in names) + ".", ""]
    margins = []
    for name in names:
        index = holds.index(best[name])
        near = [holds[j] for j in (index - 1, index + 1) if 0 <= j < len(holds)]
        top = mean_of(by[(best[name], name)]["return"])
        closest = max(near, key=lambda h, n=name: mean_of(by[(h, n)]["return"]))
        gap = 100 * (top - mean_of(by[(closest, name)]["return"])) / abs(top)
        margins.append(f"{gap:.1f}% under the {name} reward ({closest:g} m)")
    lines += ["How sharply each reward marks its optimum: the better neighbouring hold's "
              "return falls short of the optimum's by " + ", ".join(margins) + ", in percent "
              "of the optimum's return. A small margin means the reward barely tells holding "
              "the optimum from holding a neighbour (compare their accuracy above).", ""]
    if "paper" in names and "episode_length" in cell:
        d_be = cell["best_track_distance_m"]
        paper_return = abs(mean_of(by[(d_be, "paper")]["return"]))
        balance = paper_return / (cell["episode_length"] / 2)
        ladder = [w for w in PRECISION_LADDER if w <= balance]
        lines += [f"The shaped reward's weight follows one rule that looks at no learner: the "
                  f"precision term, at most `w` per AUV-step, is to be worth over the "
                  f"steady-state half of an episode about what the paper's reward pays the "
                  f"controller that holds {d_be:g} m over the whole episode, "
                  f"`w = |R_paper| / (T / 2)` = {paper_return:.0f} / {cell['episode_length'] // 2}"
                  f" = {balance:.2f}, rounded down to the 1-2-5 series "
                  f"{', '.join(f'{w:g}' for w in PRECISION_LADDER)}: "
                  f"{ladder[-1] if ladder else PRECISION_LADDER[0]:g} (the budgets use "
                  f"`jaxauv.config.PRECISION_WEIGHT` = {PRECISION_WEIGHT:g}).", ""]
    return lines + ["Data:", _provenance(cell, base), ""]


def ablation_cells(pairs: Sequence[tuple[Mapping, Mapping]], cells: Sequence[Mapping]
                   ) -> list[Mapping[str, Any]]:
    """The cross-ablations run in the condition of ``pairs``, by name."""
    key = group_key(pairs[0][1])
    return sorted((c for c in cells if c["kind"] == "learning" and ablation_of(c) is not None
                   and group_key(c) == key), key=lambda c: c["name"])


def ablation_rows(pairs: Sequence[tuple[Mapping, Mapping]], cells: Sequence[Mapping]
                  ) -> list[tuple[str, Mapping[str, Any], Mapping[str, Any] | None]]:
    """The rows of a condition's cross-ablation table, each ablation after the tuned row it
    changes: ``(label, cell, the tuned row it changes)`` (a tuned row's is itself; ``None``
    where that tuned row has not run)."""
    tuned = {r["algo"]: r for _, r in pairs}
    rows: list[tuple[str, Mapping[str, Any], Mapping[str, Any] | None]] = []
    for cell in ablation_cells(pairs, cells):
        changed = ablation_base(cell)
        reference = tuned.get(changed)
        for label, row in ((f"{LABELS[changed]} (tuned)", reference), (algo_label(cell), cell)):
            if row is not None and all(r[0] != label for r in rows):
                rows.append((label, row, reference))
    return rows


def ablation_section(pairs: Sequence[tuple[Mapping, Mapping]], cells: Sequence[Mapping],
                     base: str) -> list[str]:
    """The cross-ablations of one condition beside the tuned rows they change, with each
    ablation's paired change from its tuned row, a figure and the reading of the gap."""
    found = ablation_cells(pairs, cells)
    if not found:
        return []
    tuned = {r["algo"]: r for _, r in pairs}
    rows = [[label, interval(row["accuracy"], 100), paired_change(row, reference),
             paired_change(row, tuned.get(GAP_BASE)), interval(row["distance_error_m"]),
             update_text(row), layout_text(row["layout"], best_auv_of(row)),
             config_text(row["config"], row["algo"])]
            for label, row, reference in ablation_rows(pairs, cells)]
    figure = comparison_figure_name(pairs[0][1], "ablations")
    lines = ["### Cross-ablations", "",
             "Each from the tuned configuration, on the report seeds "
             "(`experiments/cross_ablations.py`). The change is the row's accuracy minus its "
             f"tuned row's, and the gap the row's minus {LABELS[GAP_BASE]} (tuned)'s, both "
             "seed by seed (the same seeds and evaluation keys). The gap column reads where "
             f"DSBM's lead over {LABELS[GAP_BASE]} comes from: how much of it an ablation of "
             f"DSBM keeps, and how much a part of DSBM added to {LABELS[GAP_BASE]} recovers. "
             "An ablation of another baseline is read by its change from that baseline's "
             "tuned row.",
             "", f"![the cross-ablations beside the tuned rows they change](figures/{figure})",
             ""]
    lines += _table(["policy", "accuracy %", "change (points)",
                     f"gap to {LABELS[GAP_BASE]} (points)", r"\|d - 80 m\| (m)",
                     "critic steps / samples per update", "layout", "configuration"], rows)
    reading = gap_reading(found, tuned)
    if reading:
        lines += ["", "Reading (computed from the paired gaps above):", "", *reading]
    return lines + ["", "Data:", *(_provenance(c, base) for c in found), ""]


def comparison_figure_name(cell: Mapping[str, Any], kind: str = "comparison") -> str:
    """The file name of a condition's figure: ``kind`` is ``comparison`` or ``ablations``."""
    return f"{kind}_{export.task_of(cell)}.png"


def comparison_figures(cells: Sequence[Mapping[str, Any]], directory: Path) -> list[Path]:
    """One bar chart per condition of the comparison (``docs/figures/comparison_*.png``), and
    one of its cross-ablations where any ran (``docs/figures/ablations_*.png``)."""
    from jaxauv.evaluation import plots

    def percent(cell: Mapping[str, Any]) -> np.ndarray:
        return 100 * np.asarray([np.nan if v is None else v for v in cell["accuracy"]])

    out = []
    for pairs in tuned_pairs(cells).values():
        first = pairs[0][1]
        refs = {LABELS[ref]: 100 * np.asarray(first[ref]["accuracy"], np.float64)
                for ref in summary.REFERENCES}
        rows = [(LABELS.get(r["algo"], r["algo"]), percent(r)) for _, r in pairs]
        out.append(plots.comparison_bars(rows, refs, directory / comparison_figure_name(first),
                                         f"tuned, report seeds: {condition(first)}"))
        ablations = [(label, percent(row)) for label, row, _ in ablation_rows(pairs, cells)]
        if ablations:
            out.append(plots.comparison_bars(
                ablations, refs, directory / comparison_figure_name(first, "ablations"),
                f"cross-ablations, report seeds: {condition(first)}"))
    return out


def unfinished_conditions(groups: Iterable[Sequence[tuple[Mapping, Mapping]]],
                          cells: Sequence[Mapping[str, Any]]) -> list[str]:
    """Lines on what of the comparison is not committed yet, per budget and tuning protocol that
    has a tuned report: the conditions of its table (``summary.COMPARISON_CONDITIONS``) without
    one, so that a missing section reads as not run rather than left out; and, under the current
    protocol while any run of ``make comparison`` is left (a condition may have a section and
    still lack algorithms, ablations or encoder rows), what the rest would take
    (:func:`jaxauv.study.protocols.remaining_cost`)."""
    from jaxauv.study.protocols import remaining_cost
    from jaxauv.study.tune import current_protocol

    present: dict[tuple[str, int], set] = {}
    for pairs in groups:
        for _, report in pairs:
            present.setdefault((report["budget"], summary.protocol_of(report)), set()).add(
                (report["scenario"], bool(report["current"]), report["reward"]))
    lines = []
    for (budget_name, protocol), seen in present.items():
        missing = [condition({"scenario": s, "current": c, "reward": r, "budget": budget_name,
                              "protocol": protocol})
                   for s, c, r in summary.COMPARISON_CONDITIONS if (s, c, r) not in seen]
        if missing:
            lines += [f"Conditions of the comparison with no cell committed yet, so without a "
                      f"section: {'; '.join(missing)} (`make comparison` runs them in order).",
                      ""]
        if protocol != current_protocol():
            continue
        left, total, seconds, unknown = remaining_cost(cells, budget_name)
        if left:
            lines += [f"What the rest of the comparison at budget {budget_name} would take: "
                      f"{left} of its {total} runs, about {seconds / 3600:.0f} h by the wall "
                      f"times of the committed cells on their machines"
                      + (f" ({unknown} runs without an estimate)" if unknown else "")
                      + "; a tuning in a scenario where its algorithm has none yet counts as "
                        "its report's time scaled by its tuning-to-report ratio in the other "
                        "scenario, and a report recorded only under an earlier protocol (by "
                        "older code) is scaled by the speed-up measured in its scenario where "
                        "an algorithm has reports under both.", ""]
    return lines


def protocol_section() -> list[str]:
    """The tuning protocols, from the grids file: what every tuned cell of each was selected by."""
    from jaxauv.study.tune import load_grids, seeds_of

    spec = load_grids()
    tuning, report = seeds_of(spec["tuning_seeds"]), seeds_of(spec["report_seeds"])
    limit = spec["edge_rule"]["max_extensions"]
    sizes = sorted({len(list(itertools.product(*grid.values())))
                    for grid in spec["grids"].values()})
    return [
        "## Tuning protocols", "",
        f"The sections name the protocol their cells were selected under (none: protocol 1). "
        f"Both are the same for every algorithm, with {' or '.join(map(str, sizes))} grid "
        f"configurations each, and report on seeds {report[0]}-{report[-1]}.", "",
        f"- **Protocol {spec['protocol']}** (`jaxauv tune` runs it): every grid configuration "
        f"on {len(tuning)} tuning seeds ({tuning[0]}-{tuning[-1]}, disjoint from the report "
        f"seeds), selected by mean steady-state accuracy (ties: the lower mean "
        f"\\|d - 80 m\\|). Then the edge rule, fixed before any cell ran: while the "
        f"selected value of a numeric axis lies on its edge, the selection with that axis one "
        f"step past the edge runs on the tuning seeds (the step is the grid's spacing at that "
        f"edge: the ratio of its two outermost values where all are positive, else their "
        f"difference), and selection repeats over every configuration scored. An axis grows "
        f"at most {limit} times and never to a value its field refuses. Each selected value "
        f"ends interior to its axis, at the rule's limit, or at the field's bound; "
        f"`tuning.json` and the tuning summary record every round (`extensions`), every "
        f"configuration's score and each axis's status (`axis_status`). Each scenario is "
        f"tuned without current; its cells with current retrain that selection "
        f"(`--selected-from`).",
        "- **Protocol 1**: every grid configuration on 2 tuning seeds, no edge rule; 12v4 and "
        "the cells with current retrained the 4v2 selection.", ""]


def comparison_page(cells: Sequence[Mapping[str, Any]]) -> str:
    groups = tuned_pairs(cells)
    lines = ["# The fair comparison", "", GENERATED, "",
             "Every algorithm tuned by `jaxauv tune` with the same budget: its grid from "
             "`jaxauv/data/tuning_grids.json` (the same number of configurations for every "
             "algorithm, fixed before any result was seen), trained as one vmapped sweep on "
             "the tuning seeds, the configuration with the best mean steady-state accuracy "
             "retrained on the report seeds and evaluated on their keys, with the scripted "
             "controller and the random policy on the same keys. Every off-policy algorithm "
             "runs its default layout, the same for all (shared actor, shared own-first "
             "critic, critic on every observation). Mean ± 95% Student-t interval over seeds. "
             "Critic steps / samples per update: critic optimiser steps and transitions drawn "
             "by one gradient update (MAPPO: one PPO update over its rollout). See "
             "[training](training.md#tuning) for how to run it, and "
             "`notebooks/03_comparison.ipynb` for every seed and the paired difference of any "
             "two algorithms.", ""]
    lines += protocol_section()
    if not groups:
        lines += ["No tuned comparison has been committed yet.", ""]
    lines += unfinished_conditions(groups.values(), cells)
    # every algorithm tuned anywhere belongs in every condition's table
    compared = [a for a in LABELS if any(c["kind"] == "tuning" and c["algo"] == a for c in cells)]
    statistics = current_statistics(cells)
    for pairs in groups.values():
        encoders = [c for c in ablation_cells(pairs, cells) if ablation_of(c) in ENCODER_ABLATIONS]
        lines += comparison_section(pairs, "../results/summary/", compared, encoders)
        lines += community_section(pairs[0][1], statistics)
        lines += ablation_section(pairs, cells, "../results/summary/")
    for cell in sorted((c for c in cells if c["kind"] == "reward"), key=lambda c: c["name"]):
        lines += reward_section(cell, "../results/summary/")
    return "\n".join(lines).rstrip() + "\n"
