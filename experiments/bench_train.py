"""Training throughput of every algorithm: environment transitions per second for 4v2 and 12v4
with 8 seeds vmapped (``--seeds 1 8`` for both), compile time measured separately (median of 3
timed chunks, block_until_ready).

    .venv/bin/python experiments/bench_train.py [--algos dsbm mappo ...] [--budget small]
        [--scenarios 4v2 12v4] [--seeds 8] [--iterations 20] [--cpu-devices 1]
        [--hierarchy plain hsarl] [--out results/bench/train.json]

Transitions/s counts every member's transitions (seeds x num_envs x steps) per wall second of
the jitted chunk (environment steps, buffer writes and gradient updates together).
``--hierarchy plain hsarl`` measures each configuration on the plain task and under HSARL
(``TrainConfig.hsarl``, default hierarchy) in the same run, for their ratio.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jax

from jaxauv.config import ALGORITHMS
from jaxauv.study.benchmarks import bench


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--budget", default="small")
    parser.add_argument("--scenarios", nargs="+", default=["4v2", "12v4"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[8])
    parser.add_argument("--algos", nargs="+", default=list(ALGORITHMS), choices=ALGORITHMS)
    parser.add_argument("--iterations", type=int, default=20,
                        help="training iterations per timed chunk (MAPPO: rollouts)")
    parser.add_argument("--cpu-devices", type=int, default=1,
                        help="CPU devices to shard the members over")
    parser.add_argument("--hierarchy", nargs="+", default=["plain"], choices=("plain", "hsarl"),
                        help="the plain task and / or the task under HSARL")
    parser.add_argument("--out", default="results/bench/train.json")
    args = parser.parse_args()
    jax.config.update("jax_num_cpu_devices", args.cpu_devices)
    rows = [bench(a, s, n, args.budget, iterations=args.iterations, hsarl=h == "hsarl")
            for a in args.algos for s in args.scenarios for n in args.seeds
            for h in args.hierarchy]
    print(f"{'algo':>10} {'scenario':>8} {'seeds':>5} {'hsarl':>5} {'compile+1st s':>13} "
          f"{'chunk s':>8} {'transitions/s':>13} {'updates/s/member':>16}")
    for r in rows:
        print(f"{r['algo']:>10} {r['scenario']:>8} {r['seeds']:>5} {str(r['hsarl']):>5} "
              f"{r['compile_plus_first_chunk_s']:>13.1f} "
              f"{r['chunk_s']:>8.2f} {r['transitions_per_s']:>13,.0f} "
              f"{r['updates_per_s_per_member']:>16.1f}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(rows, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
