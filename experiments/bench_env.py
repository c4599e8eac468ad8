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
import math
import platform
import statistics
import time
from pathlib import Path

import jax
import jax.numpy as jnp
from jax.sharding import NamedSharding, PartitionSpec

import jaxauv
from jaxauv import training
from jaxauv.study import summary, timing
from jaxauv.training import provenance


def make_rollout(env, params, num_envs: int, num_steps: int, num_currents: int | None):
    vec = jaxauv.VecEnv(env, num_envs, num_currents)

    def run(state, key):
        def body(carry, _):
            state, key, checksum = carry
            key, k_act, k_step = jax.random.split(key, 3)
            actions = jax.random.randint(k_act, (num_envs, env.num_agents), 0, env.num_actions)
            obs, state, reward, done, _ = vec.step(k_step, state, actions, params)
            checksum = checksum + jnp.sum(obs) * 1e-6 + jnp.sum(reward) + jnp.sum(done)
            return (state, key, checksum), None

        (state, _, checksum), _ = jax.lax.scan(body, (state, key, jnp.float32(0.0)), None,
                                               length=num_steps)
        return state, checksum

    return run


def parse_current(spec: str) -> tuple[str, int | None]:
    """``"rans:8"`` -> ("rans", 8 shared realisations); ``"rans"`` -> one per environment."""
    mode, _, shared = spec.partition(":")
    return mode, int(shared) if shared else None


def shard_batch(tree, batch_sizes: set[int], devices: list) -> tuple:
    """Place the leaves of ``tree`` whose leading axis has one of ``batch_sizes`` split over that
    axis, the rest replicated, on as many of ``devices`` as divide every batch size (the trainer's
    :func:`jaxauv.training.trainer.member_sharding` rule). Returns the placed tree and the device count."""
    split = training.member_sharding(math.gcd(*batch_sizes), devices)
    whole = NamedSharding(split.mesh, PartitionSpec())

    def place(x):
        return jax.device_put(x, split if x.ndim and x.shape[0] in batch_sizes else whole)

    return jax.tree.map(place, tree), split.mesh.size


def bench_one(name: str, current: str, num_envs: int, num_steps: int, repeats: int,
              devices: list) -> dict:
    mode, num_currents = parse_current(current)
    if num_currents is not None:
        num_currents = min(num_currents, num_envs)
    env, params = jaxauv.make(name, current=mode)
    key = jax.random.PRNGKey(0)
    _, state = jax.jit(jaxauv.VecEnv(env, num_envs, num_currents).reset)(key, params)
    state, used = shard_batch(state, {num_envs, num_currents or num_envs}, devices)
    run = make_rollout(env, params, num_envs, num_steps, num_currents)
    start = time.perf_counter()
    compiled = jax.jit(run).lower(state, key).compile()
    compile_s = time.perf_counter() - start
    jax.block_until_ready(compiled(state, key))
    times = [timing.seconds(compiled, state, jax.random.PRNGKey(i + 1))[1]
             for i in range(repeats)]
    run_s = statistics.median(times)
    env_steps = num_envs * num_steps / run_s
    return {"scenario": name, "current": current, "num_envs": num_envs, "devices": used,
            "steps": num_steps, "substeps": env.env_config.substeps, "compile_s": compile_s,
            "run_s": run_s, "env_steps_per_s": env_steps,
            "agent_steps_per_s": env_steps * env.num_agents,
            "agent_steps_per_s_repeats": [num_envs * num_steps * env.num_agents / t
                                          for t in times]}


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
