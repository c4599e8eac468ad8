"""The GPU benchmark on 12v4: environment throughput at 1k-16k environments (and the ocean
solver's at the largest), then DSBM's and MAPPO's training throughput with 8 seeds in one program; one table, one JSON file.

Run through ``experiments/bench_gpu.sh`` (which installs the carried wheels first). Timing
rules as in ``bench_env.py`` and ``bench_train.py``: compile apart from run, the median of
``--repeats`` blocked runs.

    python experiments/bench_gpu.py [--batches 1024 4096 16384] [--seeds 8]
        [--iterations 5] [--out DIR] [--allow-cpu]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax

from jaxauv.study import benchmarks

SCENARIO = "12v4"
#: the ocean solver (8 shared realisations) is timed at the largest batch only, to keep the
#: script's compiles within its time
RANS = "rans:8"
ALGOS = ("dsbm", "mappo")


def table(env_rows: list[dict], train_rows: list[dict]) -> str:
    """Both benchmarks as one fixed-width table."""
    lines = [f"{'what':<22} {'envs':>6} {'seeds':>5} {'compile s':>10} {'env-steps/s':>13}"]
    for r in env_rows:
        lines.append(f"{'env, current ' + r['current']:<22} {r['num_envs']:>6} {'-':>5} "
                     f"{r['compile_s']:>10.1f} {r['env_steps_per_s']:>13,.0f}")
    for r in train_rows:
        # transitions/s counts every member's environment steps
        lines.append(f"{'train ' + r['algo']:<22} {r['num_envs']:>6} {r['seeds']:>5} "
                     f"{r['compile_plus_first_chunk_s']:>10.1f} {r['transitions_per_s']:>13,.0f}")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", nargs="+", type=int, default=[1024, 4096, 16384])
    parser.add_argument("--steps", type=int, default=128, help="decision steps per env run")
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--iterations", type=int, default=5,
                        help="training iterations per timed chunk (MAPPO: rollouts)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("results/bench/gpu"))
    parser.add_argument("--allow-cpu", action="store_true",
                        help="run without a GPU (a dry run of the script at small sizes)")
    args = parser.parse_args()
    device = jax.devices()[0]
    if device.platform != "gpu" and not args.allow_cpu:
        raise SystemExit(f"no GPU: JAX sees {device} (pass --allow-cpu for a dry run)")
    started = time.perf_counter()
    print(f"jax {jax.__version__} on {device} ({getattr(device, 'device_kind', '?')})",
          flush=True)
    env_rows = []
    for current, batch in [("none", b) for b in args.batches] + [(RANS, max(args.batches))]:
        env_rows.append(benchmarks.bench_one(SCENARIO, current, batch, args.steps,
                                            args.repeats, jax.devices()[:1]))
        print(f"  env {current} {batch}: {env_rows[-1]['env_steps_per_s']:,.0f} env-steps/s",
              flush=True)
    train_rows = []
    for algo in ALGOS:
        train_rows.append(benchmarks.bench(algo, SCENARIO, args.seeds, "small",
                                            repeats=args.repeats, iterations=args.iterations))
        print(f"  train {algo}: {train_rows[-1]['transitions_per_s']:,.0f} env-steps/s",
              flush=True)
    print(table(env_rows, train_rows))
    args.out.mkdir(parents=True, exist_ok=True)
    record = {"jax": jax.__version__, "device": str(device),
              "device_kind": getattr(device, "device_kind", None),
              "wall_seconds": time.perf_counter() - started, "env": env_rows,
              "train": train_rows}
    path = args.out / "bench_gpu.json"
    path.write_text(json.dumps(record, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
