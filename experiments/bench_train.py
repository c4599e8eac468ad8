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
import dataclasses
import json
import time
from pathlib import Path

import jax

from jaxauv import training
from jaxauv.config import ALGORITHMS, HierarchyConfig, SweepConfig, budget
from jaxauv.study import timing


def bench(algo: str, scenario: str, seeds: int, budget_name: str, repeats: int = 3,
          iterations: int = 20, hsarl: bool = False) -> dict:
    cfg = budget(budget_name, algo=algo, scenario=scenario, sweep=SweepConfig(seeds=seeds),
                 hsarl=HierarchyConfig(enabled=hsarl))
    # a short chunk of the budget's shape, with the buffer already past min_buffer
    cfg = dataclasses.replace(cfg, total_steps=cfg.update_every * iterations * 4, chunks=4)
    cfg = dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, min_buffer=cfg.num_envs))
    fns = training.compiled_sweep(cfg)
    _, keys, hp = training.sweep_members(cfg)
    tick = time.perf_counter()
    carry = jax.block_until_ready(fns.init(keys, hp))
    carry, _ = jax.block_until_ready(fns.chunk(carry, hp))
    compile_s = time.perf_counter() - tick
    chunk_s, _ = timing.chained_median_seconds(lambda c: fns.chunk(c, hp)[0], carry,
                                               repeats=repeats)
    transitions = cfg.iterations_per_chunk * cfg.update_every * cfg.num_envs * seeds
    return {"algo": algo, "scenario": scenario, "seeds": seeds, "hsarl": hsarl,
            "num_envs": cfg.num_envs,
            "batch_size": cfg.algo.batch_size, "update_every": cfg.update_every,
            "compile_plus_first_chunk_s": compile_s, "chunk_s": chunk_s,
            "transitions_per_s": transitions / chunk_s,
            "updates_per_s_per_member": cfg.iterations_per_chunk * cfg.updates_per_iter / chunk_s,
            "devices": len(jax.devices()), "device": str(jax.devices()[0])}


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
