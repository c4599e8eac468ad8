"""3D trajectory pictures (paper Fig. 8 analogue) with matplotlib."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_trajectories_3d(traj: dict, path: str | Path, title: str = "") -> Path:
    """Draw AUV paths coloured by formation and target paths in black; save a PNG at ``path``.

    ``traj`` is the output of :func:`jaxauv.rollout.rollout` (numpy or JAX arrays).
    """
    auv = np.asarray(traj["auv_pos"])
    tgt = np.asarray(traj["target_pos"])
    formation = np.asarray(traj["assignment"])
    colours = plt.get_cmap("tab10")
    fig = plt.figure(figsize=(8, 6.5))
    ax = fig.add_subplot(projection="3d")
    for j in range(tgt.shape[1]):
        ax.plot(tgt[:, j, 0], tgt[:, j, 1], tgt[:, j, 2], color="k", lw=2.0)
        ax.scatter(*tgt[-1, j], color=colours(j % 10), edgecolor="k", marker="*", s=160,
                   label=f"target {j}")
    for i in range(auv.shape[1]):
        c = colours(int(formation[i]) % 10)
        ax.plot(auv[:, i, 0], auv[:, i, 1], auv[:, i, 2], color=c, lw=1.0, alpha=0.85)
        ax.scatter(*auv[0, i], color=c, marker="o", s=18)
        ax.scatter(*auv[-1, i], color=c, marker="^", s=30)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m] (up)")
    ax.set_title(title or "AUV (o start, ^ end; colour = formation) and target (black) paths")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
