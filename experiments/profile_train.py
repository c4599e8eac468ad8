"""Where a training iteration's time goes: each part of the trainer compiled in isolation, one
seed, the budget's shapes (``small`` by default), median of several timed calls.

    .venv/bin/python experiments/profile_train.py [--algos dsbm maddpg ...] [--scenarios 4v2 12v4]
        [--budget small] [--out results/bench/profile_train.json]

Parts, per call: ``env`` (one vectorised step of ``num_envs`` environments), ``act`` (the
exploring policy on them), ``observe`` (the buffer or rollout write, state donated so it is in
place as inside the scan), ``sample`` (one batch from the replay buffer), ``update`` (one whole
gradient update, state donated). DSBM's update is split further: ``selection`` (Eq. 15-17 and
50 for a batch, run twice per update), ``q_forward`` (every critic on a batch), ``critic_grad``
and ``actor_grad`` (value and gradient of Eq. 22 and Eq. 23). Each update also reports its
floating-point operations (XLA cost analysis) and rate, beside a float32 matmul on the same
device: how far the step is from what the hardware does, and, from a profiler trace of a few
updates, the time of the compiled update's operations by kind (``update_ops_ms``: matmuls,
gathers and scatters, while-loops, copies, the other fusions). ``dsbm[per_critic]`` is DSBM with
one feature map per critic (``AlgoConfig.feature_map="per_critic"``) instead of the shared one;
``mappo[observations]`` is MAPPO whose critic reads every observation instead of the world state
(``critic_state="observations"``).
An iteration costs ``update_every * (env + act + observe) + updates_per_iter * update``; the
environment-steps rate printed is ``update_every * num_envs`` over that.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Callable
from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp

from jaxauv import training
from jaxauv.algos import dsbm
from jaxauv.algos.common import (
    EnvSpec,
    HParams,
    Transition,
    buffer_sample,
    hparams_of,
)
from jaxauv.config import ALGORITHMS, SweepConfig, TrainConfig, budget
from jaxauv.study import timing
from jaxauv.study.profiling import gflop, matmul_gflops, matmul_share, traced_op_ms


def median_ms(fn: Callable, *args, repeats: int) -> float:
    """Median wall time of ``fn(*args)`` in ms, the first (compiling) call excluded."""
    timing.seconds(fn, *args)
    return 1e3 * timing.median_seconds(fn, *args, repeats=repeats)


def chained_ms(fn: Callable, state, *args, repeats: int):
    """Like :func:`median_ms` for ``state = fn(state, *args)`` with ``state`` donated."""
    state, _ = timing.seconds(fn, state, *args)
    median, state = timing.chained_median_seconds(fn, state, *args, repeats=repeats)
    return 1e3 * median, state


def ppo_update_gflop(cfg: TrainConfig, env, state, key: jax.Array, hp: HParams) -> float:
    """FLOPs of MAPPO's whole update. XLA counts a loop body once, so the update (a scan of
    ``ppo_epochs`` epochs, each a scan of ``num_minibatches`` steps) counts as ``prepare + m``
    with ``m`` one minibatch step; with one minibatch per epoch it counts ``prepare + 2m`` (the
    same work on twice the samples). The two give ``m`` and the total
    ``prepare + epochs * minibatches * m``."""
    def counted(minibatches: int) -> float:
        algo_cfg = dataclasses.replace(cfg.algo, num_minibatches=minibatches)
        fns = training.algorithm_for(dataclasses.replace(cfg, algo=algo_cfg), env)
        return gflop(lambda s, k: fns.update(s, k, hp)[0], state, key)

    if cfg.algo.num_minibatches != 2:
        raise ValueError("ppo_update_gflop assumes the budget's 2 minibatches per epoch")
    step = counted(1) - counted(2)
    prepare = counted(2) - step
    return prepare + cfg.algo.ppo_epochs * cfg.algo.num_minibatches * step


def dsbm_parts(cfg: TrainConfig, spec: EnvSpec, state, key: jax.Array, repeats: int) -> dict:
    """The pieces of one DSBM update on one batch of the filled buffer."""
    algo_cfg, n, a = cfg.algo, spec.num_agents, spec.num_actions
    batch = jax.jit(partial(buffer_sample, batch_size=algo_cfg.batch_size))(state.buffer, key)
    selection = jax.jit(partial(dsbm.critic_selections, algo_cfg, n))
    sel = selection(key, batch.rewards, batch.formation)
    one_hot = jax.nn.one_hot(batch.actions, a)
    targets = jnp.zeros(batch.rewards.shape)
    actor_net = dsbm.MLP((algo_cfg.hidden, algo_cfg.hidden), a)
    logit_reg = algo_cfg.logit_reg
    critic_grad = jax.jit(jax.value_and_grad(dsbm.critic_loss, argnums=1, has_aux=True),
                          static_argnums=(0, 5))
    actor_grad = jax.jit(jax.value_and_grad(dsbm.actor_loss, argnums=2), static_argnums=(0, 1))
    return {
        "selection": median_ms(selection, key, batch.rewards, batch.formation, repeats=repeats),
        "q_forward": median_ms(jax.jit(partial(dsbm.critic_values, algo_cfg)), state.critic,
                               batch.obs, one_hot, sel, repeats=repeats),
        "critic_grad": median_ms(critic_grad, algo_cfg, state.critic, batch, sel, targets, a,
                                 repeats=repeats),
        "actor_grad": median_ms(actor_grad, algo_cfg, actor_net, state.actor, state.critic,
                                batch, sel, key, logit_reg, repeats=repeats),
    }


def profile(algo: str, scenario: str, budget_name: str, repeats: int,
            variant: tuple[str, str] | None = None) -> dict:
    cfg = budget(budget_name, algo=algo, scenario=scenario, sweep=SweepConfig(seeds=1))
    if variant is not None:  # (AlgoConfig field, value)
        cfg = dataclasses.replace(cfg, algo=dataclasses.replace(cfg.algo, **dict([variant])))
    env, params = training.env_for(cfg)
    algo_fns = training.algorithm_for(cfg, env)
    spec = training.env_spec(env)
    hp = hparams_of(cfg.algo)
    key = jax.random.PRNGKey(0)
    state = jax.jit(algo_fns.init)(key, hp)
    if hasattr(state, "buffer"):  # as if past min_buffer: updates run, samples span the buffer
        state = state.replace(buffer=state.buffer.replace(
            size=jnp.int32(min(cfg.algo.buffer_size, cfg.total_steps * cfg.num_envs))))
    e = cfg.num_envs
    obs, env_state = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(jax.random.split(key, e),
                                                                      params)
    actions = jnp.zeros((e, env.num_agents), jnp.int32)
    items = Transition(obs, actions, jnp.zeros((e, env.num_agents)), obs, jnp.zeros(e),
                       jnp.zeros(e), jnp.zeros((e, env.num_agents)),
                       jnp.zeros((e, env.num_agents), jnp.int32))
    if algo_fns.world_state:
        world = jnp.zeros((e, spec.state_dim))
        items = items._replace(state=world, next_state=world)
    parts = {
        "env": median_ms(jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None))),
                         jax.random.split(key, e), env_state, actions, params, repeats=repeats),
        "act": median_ms(jax.jit(lambda s, o, k: algo_fns.act(s, o, k, True, jnp.int32(0))),
                         state, obs, key, repeats=repeats),
    }
    parts["observe"], state = chained_ms(jax.jit(algo_fns.observe, donate_argnums=0), state,
                                         items, repeats=repeats)
    if hasattr(state, "buffer"):
        parts["sample"] = median_ms(jax.jit(partial(buffer_sample,
                                                    batch_size=cfg.algo.batch_size)),
                                    state.buffer, key, repeats=repeats)
    update_gflop = (ppo_update_gflop(cfg, env, state, key, hp) if cfg.algo.on_policy
                    else gflop(lambda s, k: algo_fns.update(s, k, hp)[0], state, key))
    update = jax.jit(lambda s, k: algo_fns.update(s, k, hp)[0], donate_argnums=0)
    parts["update"], state = chained_ms(update, state, key, repeats=repeats)
    update_ops, state = traced_op_ms(update, state, key)
    if algo == "dsbm":
        parts.update(dsbm_parts(cfg, spec, state, key, repeats))
    iteration_ms = cfg.update_every * (parts["env"] + parts["act"] + parts["observe"]) \
        + cfg.updates_per_iter * parts["update"]
    name = algo if variant is None else f"{algo}[{variant[1]}]"
    return {"algo": name, "scenario": scenario, "num_envs": e, "update_every": cfg.update_every,
            "batch_size": cfg.algo.batch_size, "parts_ms": parts, "iteration_ms": iteration_ms,
            "env_steps_per_s": cfg.update_every * e / iteration_ms * 1e3,
            "update_share": cfg.updates_per_iter * parts["update"] / iteration_ms,
            "update_gflop": update_gflop,
            "update_gflops": update_gflop / (parts["update"] * 1e-3),
            "update_ops_ms": update_ops,
            "device": str(jax.devices()[0])}


#: the options profiled beside each algorithm's default: (AlgoConfig field, value)
VARIANTS = {"dsbm": [("feature_map", "per_critic")],
            "mappo": [("critic_state", "observations")]}


def table(rows: list[dict]) -> str:
    parts = ["env", "act", "observe", "sample", "update", "selection", "q_forward",
             "critic_grad", "actor_grad"]
    lines = ["| algorithm | scenario | " + " | ".join(f"{p} ms" for p in parts)
             + " | env-steps/s | update share | update GFLOP | update GFLOP/s"
             + " | matmul share of the update's operations |",
             "|---|---|" + "---|" * (len(parts) + 5)]
    for r in rows:
        cells = [f"{r['parts_ms'][p]:.2f}" if p in r["parts_ms"] else "-" for p in parts]
        lines.append(f"| {r['algo']} | {r['scenario']} | " + " | ".join(cells)
                     + f" | {r['env_steps_per_s']:,.0f} | {100 * r['update_share']:.0f}%"
                     + f" | {r['update_gflop']:.2f} | {r['update_gflops']:.1f}"
                     + f" | {100 * matmul_share(r['update_ops_ms']):.0f}% |")
    kinds = list(rows[0]["update_ops_ms"]) if rows else []
    lines += ["", "Operations of one update by kind, ms (summed over threads, from a trace):", "",
              "| algorithm | scenario | " + " | ".join(kinds) + " |",
              "|---|---|" + "---|" * len(kinds)]
    for r in rows:
        lines.append(f"| {r['algo']} | {r['scenario']} | "
                     + " | ".join(f"{r['update_ops_ms'][k]:.1f}" for k in kinds) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", default=list(ALGORITHMS), choices=ALGORITHMS)
    parser.add_argument("--scenarios", nargs="+", default=["4v2", "12v4"])
    parser.add_argument("--budget", default="small")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--no-per-critic", action="store_true",
                        help="skip DSBM with one feature map per critic")
    parser.add_argument("--out", default="results/bench/profile_train.json")
    args = parser.parse_args()
    rows = []
    for scenario in args.scenarios:
        for algo in args.algos:
            variants = [None] + VARIANTS.get(algo, [])
            if algo == "dsbm" and args.no_per_critic:
                variants = [None]
            for variant in variants:
                row = profile(algo, scenario, args.budget, args.repeats, variant)
                rows.append(row)
                print(f"{row['algo']:18s} {scenario:5s} " + " ".join(
                    f"{k}={v:.2f}" for k, v in row["parts_ms"].items())
                      + f"  -> {row['env_steps_per_s']:,.0f} env-steps/s", flush=True)
    peak = matmul_gflops()
    text = table(rows) + f"\n\nfloat32 1024x1024 matmul on one device: {peak:.1f} GFLOP/s\n"
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"rows": rows, "matmul_gflops": peak}, indent=2))
    out.with_suffix(".md").write_text(text)
    print("\n" + text)
    print(f"\nwrote {out} and {out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
