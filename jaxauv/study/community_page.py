"""The comparison page's community statistics (:mod:`jaxauv.study.marl_stats`, computed by rliable
from marl-eval's reading of the export): per condition the IQM table, the probabilities of
improvement, and the performance-profile and learning-curve figures."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jaxauv.study import ablations, export, marl_stats
from jaxauv.study.markdown import LABELS
from jaxauv.study.markdown import table as _table


def label_of(algorithm: str) -> str:
    """An exported algorithm's name on the pages."""
    return LABELS.get(algorithm) or ablations.label(algorithm) or algorithm


def current_statistics(cells: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``task -> statistics`` of the committed statistics summary, for the tasks whose cells are
    as they were when it was computed."""
    stats = next((c for c in cells if c["kind"] == "statistics"), None)
    return marl_stats.current_tasks(stats, cells)


def figure_name(task: str, kind: str) -> str:
    """``profile`` or ``curves`` figure of a task."""
    return f"{kind}_{task}.png"


def _percent(values: Sequence[float]) -> str:
    estimate, low, high = (100 * v for v in values)
    return f"{estimate:.1f} [{low:.1f}, {high:.1f}]"


def _probability(values: Sequence[float]) -> str:
    estimate, low, high = values
    return f"{estimate:.2f} [{low:.2f}, {high:.2f}]"


def improvement_of(found: Mapping[str, Any], x: str, y: str) -> list[float]:
    """``[P(x > y), low, high]`` from a task's unordered pairs (``P(y > x) = 1 - P(x > y)``)."""
    if f"{x},{y}" in found["improvement"]:
        return found["improvement"][f"{x},{y}"]
    estimate, low, high = found["improvement"][f"{y},{x}"]
    return [1 - estimate, 1 - high, 1 - low]


def community_section(cell: Mapping[str, Any], statistics: Mapping[str, Any]) -> list[str]:
    """The community statistics of the condition of ``cell``: IQM with its bootstrap interval,
    the probability of improvement of every pair, and the figures; a line saying how to compute
    them where the committed statistics do not cover the condition's cells."""
    task = export.task_of(cell)
    found = statistics.get(task)
    lines = ["### The community's statistics", ""]
    if found is None:
        return lines + ["Not computed for these cells: `make export` computes them.", ""]
    names = found["algorithms"]
    order = sorted(names, key=lambda a: -found["iqm"][a][0])
    reps = "; ".join(f"{kind} {count}" for kind, count in marl_stats.REPS.items())
    lines += [f"Computed by rliable from marl-eval's reading of `make export`'s file (task "
              f"`{task}`), over {found['seeds']} seeds: the interquartile mean (IQM) of the "
              f"final accuracy with its 95% stratified-bootstrap interval (percentile method), "
              f"and the probability that a seed of the row's algorithm scores above a seed of "
              f"the column's (Mann-Whitney, ties half), with its bootstrap interval "
              f"(replications: {reps}; seed {marl_stats.SEED}).", ""]
    lines += _table(["policy", "IQM accuracy % [95% CI]"],
                    [[label_of(a), _percent(found["iqm"][a])] for a in order])
    if len(order) > 1:
        lines += ["", "P(row > column):", ""]
        lines += _table(["", *(label_of(a) for a in order)],
                        [[label_of(x), *("-" if x == y else
                                         _probability(improvement_of(found, x, y))
                                         for y in order)] for x in order])
    lines += ["", f"![performance profiles: the fraction of seeds above each accuracy]"
                  f"(figures/{figure_name(task, 'profile')})", ""]
    if "curves" in found:
        lines += [f"![learning curves: IQM accuracy against transitions and wall time]"
                  f"(figures/{figure_name(task, 'curves')})", "",
                  "Learning curves: the IQM over the seeds of the greedy accuracy on the "
                  "curve's episodes after every chunk, with bootstrap intervals, against the "
                  "transitions per member and the sweep's training seconds.", ""]
    return lines


def community_figures(cells: Sequence[Mapping[str, Any]], directory: Path) -> list[Path]:
    """The performance profiles of every task with current statistics and, where its cells
    carry curves, its learning curves (``docs/figures/{profile,curves}_<task>.png``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from rliable import plot_utils

    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for task, found in sorted(current_statistics(cells).items()):
        names = sorted(found["algorithms"], key=lambda a: -found["iqm"][a][0])
        # an encoder row: its baseline's colour, dashed
        palette = dict(zip(LABELS, plt.get_cmap("tab10").colors, strict=False))
        colors = {label_of(a): palette.get(a.split("-")[0], "black") for a in names}
        styles = {label_of(a): "--" if a in ablations.ENCODER_ABLATIONS else "-" for a in names}
        handles = [Line2D([0], [0], color=colors[n], linestyle=styles[n], label=n)
                   for n in colors]
        profile = found["profile"]
        fig, ax = plt.subplots(figsize=(8, 4.5))
        plot_utils.plot_performance_profiles(
            {label_of(a): np.asarray(profile[a]["fraction"]) for a in names},
            100 * np.asarray(profile["taus"]),
            performance_profile_cis={label_of(a): np.asarray([profile[a]["low"],
                                                             profile[a]["high"]])
                                     for a in names},
            colors=colors, linestyles=styles, alpha=0.08, ax=ax,
            xlabel=r"final accuracy % ($\tau$)",
            ylabel=r"fraction of seeds with accuracy $> \tau$")
        ax.legend(handles=handles, fontsize=7, loc="lower left")
        ax.set_title(f"performance profiles, {task}", fontsize=9)
        fig.tight_layout()
        out.append(directory / figure_name(task, "profile"))
        fig.savefig(out[-1], dpi=110)
        plt.close(fig)
        if "curves" not in found:
            continue
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
        for a in names:
            curve = found["curves"][a]
            iqm, low, high = (100 * np.asarray(curve[k], np.float64)
                              for k in ("iqm", "low", "high"))
            for ax, x in zip(axes, (np.asarray(curve["transitions"]) / 1e3,
                                    np.asarray([np.nan if s is None else s
                                                for s in curve["seconds"]])), strict=True):
                ax.plot(x, iqm, color=colors[label_of(a)], linestyle=styles[label_of(a)],
                        label=label_of(a))
                ax.fill_between(x, low, high, color=colors[label_of(a)], alpha=0.15)
        axes[0].set_xlabel("transitions per member (k)")
        axes[1].set_xlabel("training seconds (the sweep's, compile excluded)")
        axes[0].set_ylabel("IQM accuracy % on the curve's episodes")
        axes[0].legend(fontsize=7)
        fig.suptitle(f"learning curves, {task}", fontsize=9)
        fig.tight_layout()
        out.append(directory / figure_name(task, "curves"))
        fig.savefig(out[-1], dpi=110)
        plt.close(fig)
    return out
