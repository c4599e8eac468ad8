"""Plots of training and evaluation results: learning curves, distributions, energy,
resilience under HSARL."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np


def mean_interval(values: np.ndarray, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Mean and t-interval half-width over axis 0 of ``values [seeds, T]``."""
    from scipy import stats

    mean = values.mean(0)
    if values.shape[0] < 2:
        return mean, np.zeros_like(mean)
    t = stats.t.ppf(0.5 + confidence / 2, values.shape[0] - 1)
    return mean, t * values.std(0, ddof=1) / np.sqrt(values.shape[0])


def learning_curves(metrics: dict[str, np.ndarray], members: Any, path: str | Path,
                    title: str = "") -> None:
    """Episode return and final AUV-target distance vs environment steps: one line per
    configuration (lr, tau and swept knobs), mean over its seeds with a shaded 95% t-interval.
    Iterations before the first finished episode are left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    configs = [tuple(members.configuration(k).items()) for k in range(len(members))]
    groups = list(dict.fromkeys(configs))
    varied = [i for i in range(len(groups[0])) if len({g[i][1] for g in groups}) > 1]
    for group in groups:
        rows = np.asarray([c == group for c in configs])
        started = metrics["episodes"][rows].min(0) > 0
        steps = metrics["env_steps"][rows][0][started]
        label = " ".join(f"{group[i][0]}={group[i][1]:g}" for i in varied) \
            + f" (n={rows.sum()})" if len(groups) > 1 else f"n={rows.sum()} seeds"
        for ax, name, ylabel in ((axes[0], "episode_return", "episode return per AUV"),
                                 (axes[1], "final_distance", "final AUV-target distance (m)")):
            mean, half = mean_interval(metrics[name][rows][:, started])
            ax.plot(steps, mean, label=label)
            ax.fill_between(steps, mean - half, mean + half, alpha=0.25)
            ax.set_xlabel("environment steps (per member)")
            ax.set_ylabel(ylabel)
    axes[1].axhline(80.0, color="grey", ls="--", lw=0.8, label="best tracking distance 80 m")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


ALGO_LABELS = {"dsbm": "DSBM", "maddpg": "MADDPG", "matd3": "MATD3", "masac": "MASAC",
               "maddpg_sac": "MADDPG-SAC", "maac": "MAAC", "mappo": "MAPPO"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _grid(runs: list, plt, size: tuple[float, float] = (4.6, 3.4)):
    """Figure with one panel per (current, scenario) present in ``runs``; returns
    ``(fig, {(current, scenario): ax})``."""
    scenarios = sorted({r.config.scenario for r in runs}, key=lambda s: int(s.split("v")[0]))
    currents = sorted({r.config.current for r in runs})
    fig, axes = plt.subplots(len(currents), len(scenarios), squeeze=False,
                             figsize=(size[0] * len(scenarios), size[1] * len(currents)))
    panels = {}
    for row, current in enumerate(currents):
        for col, scenario in enumerate(scenarios):
            ax = axes[row, col]
            ax.set_title(f"{scenario}, current {'on' if current else 'off'}")
            ax.grid(alpha=0.3)
            panels[(current, scenario)] = ax
    return fig, panels


def training_curves(runs: list, path: str | Path, metric: str = "episode_return",
                    ylabel: str = "episode return per AUV", reference: float | None = None,
                    *, source: str | Path | None = None) -> Path:
    """Paper Fig. 2-3 (and Fig. 9 with ``metric="final_energy"``): ``metric`` against training
    episodes, one panel per (current, scenario), one line per algorithm: mean over seeds with a
    shaded 95% t-interval. ``runs`` are :class:`jaxauv.training.run_dir.Run` objects, read from the
    folder ``source`` (named in the error when ``runs`` is empty)."""
    if not runs:  # an empty figure grid would fail deep in matplotlib, far from the cause
        where = f"in {source}" if source is not None else "(no folder named: pass source=)"
        raise ValueError(f"training_curves got no runs: no finished run directory {where}; "
                         "`make sweep` or `jaxauv train` writes one")
    plt = _pyplot()
    fig, panels = _grid(runs, plt)
    for run in sorted(runs, key=lambda r: list(ALGO_LABELS).index(r.config.algo.name)):
        values, episodes = run.metrics[metric], run.metrics["episodes"]
        started = episodes.min(0) > 0
        if not started.any():
            continue
        mean, half = mean_interval(values[:, started])
        x = episodes.mean(0)[started]
        ax = panels[(run.config.current, run.config.scenario)]
        name = run.config.algo.name
        ax.plot(x, mean, label=f"{ALGO_LABELS.get(name, name)}", lw=1.6 if name == "dsbm" else 1.0)
        ax.fill_between(x, mean - half, mean + half, alpha=0.2)
    for ax in panels.values():
        if reference is not None:
            ax.axhline(reference, color="grey", ls="--", lw=0.8)
        ax.set_xlabel("training episodes (per seed, all envs)")
        ax.set_ylabel(ylabel)
        if ax.lines:
            ax.legend(fontsize=7)
    return _save(fig, path, plt)


def distributions(series: dict[str, dict], path: str | Path, title: str = "") -> Path:
    """Paper Fig. 4-7: AUV-target distance and velocity-difference distributions, one line per
    entry of ``series`` (label -> a policy summary of ``episodes.json`` holding ``distance`` and
    ``velocity_difference`` distributions of :func:`jaxauv.evaluation.evaluate.distribution`), as fractions
    of AUV-steps per bin."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for label, summary in series.items():
        for ax, key in zip(axes, ("distance", "velocity_difference"), strict=True):
            dist = summary[key]
            edges, counts = np.asarray(dist["edges"]), np.asarray(dist["counts"], float)
            frac = counts / max(dist["n"], 1)
            ax.stairs(frac, edges, label=label)
    axes[0].axvline(80.0, color="grey", ls="--", lw=0.8, label="best tracking distance 80 m")
    axes[0].set_xlabel("AUV-target distance (m)")
    axes[1].set_xlabel("AUV-target velocity difference (m/s)")
    for ax in axes:
        ax.set_ylabel("fraction of AUV-steps per bin")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title)
    return _save(fig, path, plt)


def energy_curves(series: dict[str, list], path: str | Path, decision_dt: float,
                  title: str = "") -> Path:
    """Paper Fig. 9 (over an episode): remaining system energy as a fraction of the initial,
    mean over episodes, one line per entry of ``series`` (label -> ``[T]`` fractions)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, curve in series.items():
        curve = np.asarray(curve, float)
        ax.plot(np.arange(1, len(curve) + 1) * decision_dt / 60.0, curve, label=label)
    ax.set_xlabel("episode time (min)")
    ax.set_ylabel("remaining system energy (fraction of initial)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title)
    return _save(fig, path, plt)


def resilience(series: dict[str, dict], path: str | Path, title: str = "") -> Path:
    """Accuracy (and share of targets tracked) against failed AUVs and against link loss under
    HSARL: one line per entry of ``series`` (label -> a ``resilience.json`` of
    :func:`jaxauv.study.resilience.resilience_run`), the learned policy's mean over seeds with 95%
    t-interval bars, and the scripted controller of the first entry (dashed). Failures are
    drawn at the link loss closest to 0.1; the link-loss sweep has no failures (the fewest)."""
    plt = _pyplot()
    first = next(iter(series.values()))
    loss_ref = min(first["link_losses"], key=lambda p: abs(p - 0.1))
    fewest = min(first["failures"])
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    panels = ((axes[0], "failures", "link_loss", loss_ref, "accuracy",
               f"failed AUVs per episode (link loss {loss_ref:g})", "steady-state accuracy"),
              (axes[1], "link_loss", "failures", fewest, "accuracy",
               f"link loss probability ({fewest} failed)", "steady-state accuracy"),
              (axes[2], "failures", "link_loss", loss_ref, "tracked",
               f"failed AUVs per episode (link loss {loss_ref:g})",
               "share of targets tracked (within 100 m)"))
    lines = [(label, result, "learned", "-") for label, result in series.items()]
    lines.append(("scripted controller", first, "scripted", "--"))
    for ax, x_name, fixed_name, fixed, score, xlabel, ylabel in panels:
        for label, result, policy, style in lines:
            rows = sorted((s for s in result["settings"] if s[fixed_name] == fixed),
                          key=lambda s: s[x_name])
            x = [s[x_name] for s in rows]
            y = [np.nan if s[policy][score]["mean"] is None else s[policy][score]["mean"]
                 for s in rows]
            err = [0.0 if s[policy][score]["ci95"] is None else s[policy][score]["ci95"]
                   for s in rows]
            ax.errorbar(x, y, yerr=err, ls=style, marker="o", ms=3, capsize=3, label=label)
        ax.set_xticks(sorted({s[x_name] for s in first["settings"]}))
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    # the coverage panel's lines sit near 1: its lower part has room for the legend
    axes[2].legend(fontsize=7, loc="lower left")
    fig.suptitle(title)
    return _save(fig, path, plt)


def _save(fig, path: str | Path, plt, dpi: int = 120) -> Path:
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def comparison_bars(rows: list[tuple[str, np.ndarray]], references: dict[str, np.ndarray],
                    path: str | Path, title: str) -> Path:
    """A horizontal bar per algorithm: the mean steady-state accuracy (%) over its seeds with the
    95% t-interval as an error bar and every seed as a dot; ``references`` (e.g. the scripted
    controller) as shaded bands at their mean ± interval. ``rows``: ``(label, per-seed values
    in %)`` from the top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxauv.evaluation.metrics import t_interval

    # wide enough for the longest label beside an axis of about 4 inches
    width = max(6.5, 4.9 + 0.075 * max(len(label) for label, _ in rows))
    fig, ax = plt.subplots(figsize=(width, 0.45 * len(rows) + 1.8))
    y = np.arange(len(rows))[::-1]
    for k, (_, values) in enumerate(rows):
        values = np.asarray([v for v in values if np.isfinite(v)], np.float64)
        mean, half = t_interval(values)
        ax.barh(y[k], mean, color="tab:blue", alpha=0.6)
        ax.errorbar(mean, y[k], xerr=0 if np.isnan(half) else half, color="k", capsize=3)
        ax.plot(values, np.full_like(values, y[k]), ".", color="k", ms=3)
    colours = iter(("tab:green", "tab:red", "tab:grey"))
    for name, values in references.items():
        mean, half = t_interval(np.asarray(values, np.float64))
        colour = next(colours)
        ax.axvspan(mean - half, mean + half, color=colour, alpha=0.2)
        ax.axvline(mean, color=colour, lw=1, label=f"{name} ({mean:.1f}%)")
    ax.set_yticks(y, [label for label, _ in rows])
    ax.set_xlim(0, 100)
    ax.set_xlabel("steady-state tracking accuracy (%): mean ± 95% interval, dots: seeds",
                  fontsize=9)
    fig.suptitle(title, fontsize=10)
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, fontsize=8, frameon=False)
    return _save(fig, path, plt, dpi=110)


def accuracy_curves(series: dict[str, dict[str, np.ndarray]], path: str | Path,
                    scripted: float | None = None, target: float | None = None,
                    title: str = "", ylabel: str = "window accuracy (%)") -> None:
    """Window accuracy against transitions (left) and training wall seconds (right), one line
    per entry of ``series`` (mean over members, shaded 95% t-interval; points where a member
    has no value are left out of that member's mean).

    Args:
        series: ``{label: {"transitions": [P], "seconds": [P] (or absent: left panel only),
            "accuracy": [M, P] (0-1)}}``.
        path: the PNG to write.
        scripted: the scripted controller's accuracy on the same episodes (0-1), drawn as a line.
        target: the time-to-accuracy threshold (0-1), drawn dotted.
        title: the figure's title.
        ylabel: the vertical axis's label.
    """
    if not series:
        raise ValueError(f"accuracy_curves needs at least one curve to draw into {path}")
    plt = _pyplot()
    legend_rows = math.ceil((len(series) + 2) / 3)  # the curves, scripted and target lines
    fig, axes = plt.subplots(1, 2, figsize=(11, 4 + 0.25 * legend_rows))
    for label, data in series.items():
        accuracy = 100 * np.atleast_2d(np.asarray(data["accuracy"], np.float64))
        valid = np.isfinite(accuracy).all(0)
        mean, half = mean_interval(accuracy[:, valid])
        for ax, x in ((axes[0], data["transitions"]), (axes[1], data.get("seconds"))):
            if x is None:
                continue
            x = np.asarray(x, np.float64)[valid]
            line, = ax.plot(x, mean, marker=".", label=f"{label} (n={accuracy.shape[0]})")
            ax.fill_between(x, mean - half, mean + half, alpha=0.2, color=line.get_color())
    for ax, xlabel in ((axes[0], "transitions per member"),
                       (axes[1], "training wall time (s, compile excluded)")):
        if scripted is not None:
            ax.axhline(100 * scripted, color="black", lw=1.0, label="scripted controller")
        if target is not None:
            ax.axhline(100 * target, color="black", ls=":", lw=1.0, label="time-to-accuracy level")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
    # below both panels: inside one, the legend would hide the curves it names
    handles, labels = axes[0].get_legend_handles_labels()
    legend = fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.canvas.draw()
    height = legend.get_window_extent().height / fig.bbox.height
    fig.subplots_adjust(bottom=height + 0.12)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def accuracy_curve(curve: Any, path: str | Path, title: str = "") -> None:
    """:func:`accuracy_curves` of one run's :class:`jaxauv.evaluation.curves.Curve`: its window and hold
    accuracy, with the scripted controller's window accuracy on the same episodes."""
    from jaxauv.evaluation.curves import TARGET_FRACTION

    base = {"transitions": curve.transitions, "seconds": curve.seconds}
    series = {"window accuracy": {**base, "accuracy": curve.scores["accuracy"]},
              "hold accuracy": {**base, "accuracy": curve.scores["hold_accuracy"]}}
    scripted = float(np.nanmean(curve.scripted["accuracy"])) if curve.scripted else None
    accuracy_curves(series, path, scripted,
                    None if scripted is None else TARGET_FRACTION * scripted,
                    title=f"{title}: greedy policy on {curve.episodes} episodes per member",
                    ylabel="tracking accuracy (%)")
