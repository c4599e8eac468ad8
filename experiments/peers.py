"""JaxMARL's own baselines (ippo_ff_mpe.py, pqn_vdn_ff.py), unchanged, on a jaxauv scenario: a
learning curve over TOTAL_TIMESTEPS budgets, scored by jaxauv's evaluation, written as
``time_to_accuracy`` summaries (:mod:`jaxauv.study.peers`; docs/jaxmarl.md, "JaxMARL's baselines
beside jaxauv's").

    bash experiments/fetch_jaxmarl.sh          # once: JaxMARL's baselines into .jaxmarl/
    .venv/bin/python experiments/peers.py --timesteps 250000 500000 1000000 2000000 --seeds 8

Needs the ``peers`` extra (hydra-core, omegaconf, wandb: the scripts import them).
"""

from __future__ import annotations

import os

# one intra-op thread: seed-vmapped JaxMARL programs can deadlock XLA:CPU otherwise
# (docs/jaxmarl.md, "Seeds vmapped in one program"); read when jax starts its CPU backend
os.environ.setdefault("PJRT_NPROC", "1")
os.environ.setdefault("WANDB_MODE", "disabled")

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402


def main() -> None:
    from jaxauv.study import peer_scripts, peers, summary
    from jaxauv.training import provenance

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--peers", nargs="+", default=list(peer_scripts.PEERS),
                        choices=list(peer_scripts.PEERS))
    parser.add_argument("--timesteps", nargs="+", type=int, default=list(peer_scripts.TIMESTEPS),
                        help="TOTAL_TIMESTEPS budgets (env steps per seed), one run each")
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--scenario", default="4v2", choices=["4v2", "6v3", "12v4"])
    parser.add_argument("--current", default="off", choices=["off", "on"])
    parser.add_argument("--reward", default="shaped", choices=["shaped", "paper"])
    parser.add_argument("--checkout", type=Path, default=peer_scripts.CHECKOUT,
                        help="JaxMARL's baselines (experiments/fetch_jaxmarl.sh)")
    parser.add_argument("--summary-dir", type=Path, default=summary.SUMMARY_DIR)
    args = parser.parse_args()
    if len(args.timesteps) < 2:
        parser.error("--timesteps needs at least two budgets: a curve point counts only when "
                     "the next one holds it")
    try:
        peer_scripts.checkout_commit(args.checkout)
    except FileNotFoundError as err:
        parser.exit(2, f"{err}\n")
    cfg = peers.evaluation_config(args.scenario, args.current == "on", args.reward)
    command = provenance.command_line()
    for name in args.peers:
        tick = time.perf_counter()
        measurement = peers.measure(peer_scripts.PEERS[name], cfg, args.timesteps, args.seeds,
                                    args.checkout)
        cell = peers.summary_of(measurement, command, time.perf_counter() - tick)
        path = summary.write(cell, args.summary_dir)
        reached = sum(v is not None for v in cell["seconds"])
        print(f"{name}: {reached} of {len(cell['seeds'])} seeds reach "
              f"{100 * cell['fraction']:.0f}% of the scripted level; wrote {path}", flush=True)


if __name__ == "__main__":
    main()
