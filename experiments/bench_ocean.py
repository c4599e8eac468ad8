"""Throughput of the RANS ocean solver (jaxauv.env.ocean) on its own.

Solver part: one step on 16x16x4, 32x32x8 and 64x64x16 grids (default domain, dt = 2 s), for a
single field and vmapped over 64 and 1024 fields. For each combination it reports the compile time,
the latency of one jitted ``step`` call that donates its state, as a Python loop of steps would
(median of ``--call-repeats`` timed calls, each ended by ``jax.block_until_ready``), and the
throughput of a jitted ``lax.fori_loop`` of steps (median of ``--repeats`` runs), in
field-steps/s. Combinations whose state would exceed ``--max-mib`` are skipped and listed.

The solver inside the environment (one realisation per env, or K shared per batch) is measured by
``experiments/bench_env.py --currents none rans rans:8``.

``--scheme rk2`` times the SSP-RK2 stepper instead of the default Adams-Bashforth 2 (twice the
tendencies and projections per step).

``--threads 1`` runs on one core. XLA's CPU runtime sizes its thread pool from the process's CPU
affinity, and on a small machine a single 32x32x8 field is faster on one thread: its ~40 kernels of
~8k cells each are too small to split, and handing them between threads costs more than it saves.

    python experiments/bench_ocean.py --quick --json bench_ocean.json
    python experiments/bench_ocean.py --quick --threads 1
    python experiments/bench_ocean.py --quick --scheme rk2
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import jax

from jaxauv.env import ocean
from jaxauv.study import timing

GRIDS = ((16, 16, 4), (32, 32, 8), (64, 64, 16))
BATCHES = (1, 64, 1024)


def limit_threads(threads: int) -> list[int]:
    """Run this script on its first ``threads`` allowed cores and return them. XLA sizes its CPU
    thread pool from the affinity when JAX first computes, which importing jaxauv already does, so
    a process that must shrink its affinity restarts itself under the new one."""
    allowed = sorted(os.sched_getaffinity(0))
    if not 1 <= threads <= len(allowed):
        raise ValueError(f"--threads={threads} is invalid: need 1..{len(allowed)} (the cores this "
                         "process may use)")
    if threads < len(allowed):
        os.sched_setaffinity(0, allowed[:threads])
        os.execv(sys.executable, [sys.executable, *sys.argv])
    return allowed


def _state_mib(shape: tuple[int, int, int], batch: int) -> float:
    # velocity, dudt, tendency, force: 4 fields of 3 float32 components per cell
    return 4 * 3 * 4 * batch * shape[0] * shape[1] * shape[2] / 2**20


def _call_latency(compiled, states, repeats: int):
    """Median time of one call that consumes (donates) its state and returns the next, as a
    Python loop of steps would; returns it with the last state."""
    return timing.chained_median_seconds(compiled, states, repeats=repeats)


def bench_solver(shape: tuple[int, int, int], batch: int, repeats: int, call_repeats: int,
                 loop_seconds: float, scheme: str = "ab2") -> dict:
    # The viscosity cap only clips, so it changes no arithmetic; 20 m^2/s (default 100) lets the
    # default 2 s step pass the AB2 stability limits on the 64x64x16 grid too.
    config = ocean.OceanConfig(shape=shape, scheme=scheme, nu_h_max=20.0,
                               courant_max=0.8 if scheme == "rk2" else 0.5)
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    init = jax.jit(jax.vmap(lambda k: ocean.random_init(config, k)))
    states = jax.block_until_ready(init(keys))

    def one(s):
        return ocean.step(config, s)

    step_fn = jax.vmap(one) if batch > 1 else one
    states = states if batch > 1 else jax.tree.map(lambda x: x[0], states)
    start = time.perf_counter()
    compiled = jax.jit(step_fn, donate_argnums=0).lower(states).compile()
    compile_s = time.perf_counter() - start
    _, states = _call_latency(compiled, states, 1)  # warm-up
    step_s, states = _call_latency(compiled, states, call_repeats)
    # Enough steps per loop run for about ``loop_seconds``.
    n_steps = max(1, min(1000, round(loop_seconds / max(step_s, 1e-6))))
    loop = jax.jit(lambda s: jax.lax.fori_loop(0, n_steps, lambda _, x: step_fn(x), s))
    start = time.perf_counter()
    loop_compiled = loop.lower(states).compile()
    loop_compile_s = time.perf_counter() - start
    timing.seconds(loop_compiled, states)
    loop_s = timing.median_seconds(loop_compiled, states, repeats=repeats)
    return {
        "grid": "x".join(map(str, shape)), "batch": batch, "scheme": scheme,
        "compile_s": compile_s,
        "loop_compile_s": loop_compile_s, "step_call_ms": 1e3 * step_s,
        "loop_steps": n_steps, "loop_ms_per_step": 1e3 * loop_s / n_steps,
        "field_steps_per_s": batch * n_steps / loop_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="fewer combinations (no 1024 batch, 64^3-class grid single only)")
    parser.add_argument("--json", metavar="OUT", help="write the results to this JSON file")
    parser.add_argument("--repeats", type=int, default=3, help="timed loop runs per measurement")
    parser.add_argument("--call-repeats", type=int, default=30,
                        help="timed single step calls (the latency median)")
    parser.add_argument("--loop-seconds", type=float, default=0.3,
                        help="target duration of one timed fori_loop run")
    parser.add_argument("--max-mib", type=float, default=2048.0,
                        help="skip combinations whose state exceeds this many MiB")
    parser.add_argument("--scheme", choices=ocean.SCHEMES, default="ab2",
                        help="time scheme of the solver (default ab2)")
    parser.add_argument("--threads", type=int, default=None,
                        help="run on this many cores (default: all the process may use)")
    args = parser.parse_args()
    cores = (limit_threads(args.threads) if args.threads is not None
             else sorted(os.sched_getaffinity(0)))
    print(f"scheme {args.scheme}, running on {len(cores)} core(s): {cores}")

    rows, skipped = [], []
    for shape in GRIDS:
        for batch in BATCHES:
            mib = _state_mib(shape, batch)
            if args.quick and (batch == 1024 or (shape == GRIDS[-1] and batch > 1)):
                skipped.append(f"{'x'.join(map(str, shape))} x{batch} (--quick)")
            elif mib > args.max_mib:
                skipped.append(f"{'x'.join(map(str, shape))} x{batch} (~{mib:.0f} MiB state "
                               f"> --max-mib {args.max_mib:.0f})")
            else:
                rows.append(bench_solver(shape, batch, args.repeats,
                                         args.call_repeats if batch == 1 else args.repeats,
                                         args.loop_seconds, args.scheme))
                r = rows[-1]
                print(f"{r['grid']:>9} x{r['batch']:<5} compile {r['compile_s']:6.2f} s  "
                      f"step call {r['step_call_ms']:9.3f} ms  loop {r['loop_ms_per_step']:9.3f} "
                      f"ms/step  {r['field_steps_per_s']:10.1f} field-steps/s", flush=True)
    for s in skipped:
        print(f"skipped {s}")
    if args.json:
        os.makedirs(os.path.dirname(args.json) or ".", exist_ok=True)
        meta = {"jax": jax.__version__, "device": str(jax.devices()[0]),
                "machine": platform.machine(), "processor": platform.processor(),
                "repeats": args.repeats, "call_repeats": args.call_repeats, "quick": args.quick,
                "cores": cores, "scheme": args.scheme}
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "solver": rows, "skipped": skipped}, f, indent=2)


if __name__ == "__main__":
    main()
