"""The throughput benchmarks as functions (``experiments/bench_env.py``, ``bench_train.py`` and
``bench_gpu.py`` run them): the environment's decision steps per second for a batch of
environments, and a training chunk's transitions and updates per second; compile timed apart,
the median of repeated calls (:mod:`jaxauv.study.timing`)."""

from __future__ import annotations

import dataclasses
import math
import statistics
import time

import jax
import jax.numpy as jnp
from jax.sharding import NamedSharding, PartitionSpec

import jaxauv
from jaxauv import training
from jaxauv.config import HierarchyConfig, SweepConfig, budget
from jaxauv.study import timing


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
