"""Plots of training results (learning curves for now)."""

from __future__ import annotations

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
    (lr, tau) group, mean over its seeds with a shaded 95% t-interval. Iterations before the
    first finished episode are left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    groups = sorted({(float(lr), float(tau)) for lr, tau in zip(members.lr, members.tau, strict=True)})
    for lr, tau in groups:
        rows = (members.lr == np.float32(lr)) & (members.tau == np.float32(tau))
        started = metrics["episodes"][rows].min(0) > 0
        steps = metrics["env_steps"][rows][0][started]
        label = f"lr={lr:.0e} tau={tau:g} (n={rows.sum()})" if len(groups) > 1 else \
            f"n={rows.sum()} seeds"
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
