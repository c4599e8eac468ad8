"""Environment throughput: ``jit(scan(vmap(step)))`` with random actions (``make bench``).

For each scenario, current mode and batch size: compile time (``lower().compile()``) apart from
run time, run time the median of ``--repeats`` calls of ``--steps`` decision steps after a warm-up,
each blocked with ``jax.block_until_ready``. Auto-reset is on (as in training and in
JaxMARL's own environment benchmarks) through :class:`jaxauv.VecEnv`, whose reset runs under a
``lax.cond`` only on steps where an episode ends. Observations and rewards are folded into a
checksum so XLA cannot drop them. Prints a table; writes JSON.

``--devices N`` starts JAX with N CPU devices and shards the batch of environments over them: one
program per device, so each core runs its own share. A batch that N does not divide runs on the
largest number of them that divides it.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import jax

from jaxauv.study import summary
from jaxauv.study.benchmarks import bench_one
from jaxauv.training import provenance


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenarios", nargs="+", default=["4v2", "6v3", "12v4"])
    parser.add_argument("--currents", nargs="+", default=["none", "analytic", "rans:8"],
                        help="current modes; 'rans:K' shares K solver realisations per batch")
    parser.add_argument("--batches", nargs="+", type=int, default=[1, 64, 1024, 4096])
    parser.add_argument("--steps", type=int, default=128)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="12v4, current off, batch 1024 only")
    parser.add_argument("--devices", type=int, default=1,
                        help="CPU devices to shard each batch over (e.g. one per core)")
    parser.add_argument("--json", default=None, help="write the results here")
    parser.add_argument("--summary", default=None, metavar="NAME",
                        help="also write the results summary results/summary/benchmark_NAME.json "
                             "(the data `make docs` reads)")
    args = parser.parse_args()
    started = time.perf_counter()
    if args.quick:
        args.scenarios, args.currents, args.batches = ["12v4"], ["none"], [1024]
    if args.devices < 1:
        parser.error(f"--devices={args.devices} is invalid: need >= 1")
    if args.devices > 1:
        # Before the first computation: JAX fixes its CPU devices when the backend starts.
        jax.config.update("jax_num_cpu_devices", args.devices)
    devices = jax.devices()[:args.devices]

    print(f"jax {jax.__version__} on {jax.devices()[0].platform} ({platform.processor() or '?'}), "
          f"{args.steps} decision steps, median of {args.repeats}, batch over "
          f"{len(devices)} device(s)")
    header = (f"{'scenario':>8} {'current':>9} {'envs':>6} {'compile s':>10} {'run s':>8} "
              f"{'env-steps/s':>12} {'agent-steps/s':>14}")
    print(header)
    rows = []
    for name in args.scenarios:
        for current in args.currents:
            for batch in args.batches:
                row = bench_one(name, current, batch, args.steps, args.repeats, devices)
                rows.append(row)
                note = "" if row["devices"] == len(devices) else f"  (on {row['devices']} device(s))"
                print(f"{name:>8} {current:>9} {batch:>6} {row['compile_s']:>10.2f} "
                      f"{row['run_s']:>8.3f} {row['env_steps_per_s']:>12,.0f} "
                      f"{row['agent_steps_per_s']:>14,.0f}{note}", flush=True)
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"jax": jax.__version__, "backend": jax.devices()[0].platform,
                "device": str(jax.devices()[0]), "devices": len(devices)}
        path.write_text(json.dumps({"meta": meta, "results": rows}, indent=2))
        print(f"wrote {path}")
    if args.summary:
        cell = summary.benchmark_summary(
            f"benchmark_{args.summary}", provenance.command_line(), time.perf_counter() - started,
            [{"scenario": r["scenario"], "current": r["current"], "envs": r["num_envs"],
              "devices": r["devices"], "values": r["agent_steps_per_s_repeats"]} for r in rows],
            metric="agent-steps/s", unit="agent steps per second",
            title=f"Environment throughput: jit(scan(vmap(step))), random actions, auto-reset, "
                  f"{args.steps} decision steps of {rows[0]['substeps']} physics sub-steps")
        print(f"wrote {summary.write(cell)}")


if __name__ == "__main__":
    main()
