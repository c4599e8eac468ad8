"""Draw one episode's ASMA formation assignment (12v4, ``assignment="asma_balanced"``).

Left: top view of the start, AUVs coloured by formation (local controllers as stars), lines to
their targets. Right: the ASMA score matrix S (Eq. 8-14) with the assigned cells outlined, coloured by its
target-dependent part (S minus its row mean).
Prints the formation sizes and writes ``results/assignment/assignment_12v4_seed{seed}.png``.
"""

from __future__ import annotations

import argparse
import pathlib

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxauv  # noqa: E402
from jaxauv import hierarchy as hsarl  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="results/assignment")
    args = parser.parse_args()

    env, params = jaxauv.make("12v4", current=False, assignment="asma_balanced")
    wrapper = hsarl.HSARLWrapper(env)
    _, (state, hs) = jax.jit(wrapper.reset)(jax.random.PRNGKey(args.seed), params)
    records = hsarl.status(state, hs.auv_version, 0.0, 0.0)
    targets = hsarl.TargetView(pos=state.target_pos, vel=state.target_vel, stamp=0.0)
    scores, _ = hsarl.assignment_scores("asma_balanced", records, targets, state)
    scores = np.asarray(scores)
    assignment = np.asarray(state.assignment)
    hosts = np.asarray(hs.lc_host)
    auv = np.asarray(state.auv_pos)
    tgt = np.asarray(state.target_pos)
    n, m = scores.shape

    sizes = np.bincount(assignment, minlength=m)
    print(f"12v4 seed {args.seed}: formation sizes {sizes.tolist()}, LC-AUVs {hosts.tolist()}")
    for j in range(m):
        print(f"  target {j}: AUVs {np.flatnonzero(assignment == j).tolist()} (LC {hosts[j]})")

    colours = plt.get_cmap("tab10")(np.arange(m))
    fig, (ax, ax_s) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [1.3, 1]})
    for i in range(n):
        j = assignment[i]
        ax.plot([auv[i, 0], tgt[j, 0]], [auv[i, 1], tgt[j, 1]], color=colours[j], lw=0.8,
                alpha=0.6)
        is_lc = i in hosts
        ax.scatter(auv[i, 0], auv[i, 1], color=colours[j], s=220 if is_lc else 60,
                   marker="*" if is_lc else "o", edgecolor="black", linewidth=0.8, zorder=3)
        ax.annotate(str(i), auv[i, :2], textcoords="offset points", xytext=(6, 4), fontsize=8)
    for j in range(m):
        ax.scatter(tgt[j, 0], tgt[j, 1], color=colours[j], marker="X", s=160, edgecolor="black",
                   zorder=4, label=f"target {j} ({sizes[j]} AUVs)")
    ax.scatter([], [], marker="*", color="grey", edgecolor="black", s=220, label="LC-AUV")
    ax.scatter([0.0], [0.0], marker="s", color="white", edgecolor="black", s=80,
               label="USV-GC (surface)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("Formations at the start (top view)")
    ax.legend(loc="best", fontsize=8)

    # Eq. 10-13 add the same amount to a whole row, so colour the target-dependent part only.
    centred = scores - scores.mean(axis=1, keepdims=True)
    image = ax_s.imshow(centred, cmap="coolwarm", aspect="auto")
    for i in range(n):
        ax_s.add_patch(plt.Rectangle((assignment[i] - 0.5, i - 0.5), 1, 1, fill=False,
                                     edgecolor="red", lw=2))
        for j in range(m):
            ax_s.text(j, i, f"{scores[i, j]:.3f}", ha="center", va="center", fontsize=7)
    ax_s.set_xticks(range(m), [f"T{j}" for j in range(m)])
    ax_s.set_yticks(range(n), [f"AUV {i}" + (" (LC)" if i in hosts else "") for i in range(n)])
    ax_s.set_title("ASMA score S (text); colour: S - row mean; red: assigned")
    fig.colorbar(image, ax=ax_s, shrink=0.8, label="S - row mean")
    fig.tight_layout()

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"assignment_12v4_seed{args.seed}.png"
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
