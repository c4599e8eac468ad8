"""What the JaxMARL adapter costs: the same IPPO loop through it and on the raw environment.

``experiments/jaxmarl_ippo.py``'s loop (JaxMARL's feed-forward IPPO shape: 16 envs x 128 steps,
4 epochs x 4 minibatches, 64-64 actor-critic) runs twice per scenario, compiled apart:

* ``jaxmarl``: ``jaxmarl.wrappers.baselines.LogWrapper(jaxauv.env.jaxmarl.make(...))``: per-agent
  dicts, JaxMARL's auto-reset and episode log;
* ``raw``: the jaxauv env behind :class:`jaxmarl_ippo.RawEnv`: arrays, jaxauv's own
  ``LogWrapper`` (auto-reset included), the same per-agent info.

With ``--mappo``, jaxauv's own MAPPO trainer (:mod:`jaxauv.algos.mappo`, one member) runs in
the same shape beside them: 16 envs x 128-step rollouts, 4 epochs x 4 minibatches, 64 hidden
units, the same number of PPO updates; ``mappo_ratio`` is its env-steps/s over the raw IPPO loop's.
MAPPO's centralised critic (the agent's own and every agent's observation) and LayerNorms stay:
the ratio prices them.

Runs alternate (raw, adapter, raw, ...) so that drifts of a shared machine hit both; each time is
the median of ``--repeats`` runs after compilation (``jax.block_until_ready``). The reported
``overhead`` is ``t_jaxmarl / t_raw - 1``.

    .venv/bin/python experiments/bench_jaxmarl.py --scenarios 4v2 12v4 [--mappo] --json results/bench/jaxmarl.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import jax

sys.path.insert(0, str(Path(__file__).resolve().parent))

import jaxmarl_ippo as ippo  # noqa: E402
from jaxmarl.wrappers.baselines import LogWrapper  # noqa: E402

import jaxauv  # noqa: E402
from jaxauv.env import jaxmarl as auv_marl  # noqa: E402
from jaxauv.study import timing  # noqa: E402


def compiled(env, config):
    key = jax.random.PRNGKey(0)
    start = time.perf_counter()
    fn = jax.jit(ippo.make_train(config, env)).lower(key).compile()
    return fn, time.perf_counter() - start


def mappo_chunk(scenario: str, config: dict, updates: int):
    """jaxauv's MAPPO at the IPPO loop's shape: a ``run`` callable (one chunk of ``updates``
    rollouts and PPO updates, its carry passed on) and its compile-plus-first-call seconds."""
    import dataclasses

    from jaxauv import training
    from jaxauv.config import budget

    env, _ = jaxauv.make(scenario, current=False)
    cfg = budget("small", algo="mappo", scenario=scenario, num_envs=config["NUM_ENVS"],
                 update_every=config["NUM_STEPS"], total_steps=config["NUM_STEPS"] * updates,
                 chunks=1, episode_length=env.env_config.episode_length)
    cfg = dataclasses.replace(cfg, algo=dataclasses.replace(
        cfg.algo, ppo_epochs=config["UPDATE_EPOCHS"], num_minibatches=config["NUM_MINIBATCHES"],
        hidden=64)).validate()
    fns = training.compiled_sweep(cfg, shard=False)
    _, keys, hp = training.sweep_members(cfg)
    state = {"carry": fns.init(keys, hp)}

    def run(_key):
        state["carry"], metrics = fns.chunk(state["carry"], hp)  # the chunk donates its carry
        return metrics

    start = time.perf_counter()
    jax.block_until_ready(run(None))
    return run, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=["4v2", "12v4"])
    parser.add_argument("--updates", type=int, default=4, help="PPO updates per timed run")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--mappo", action="store_true",
                        help="also time jaxauv's MAPPO trainer in the same shape")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    for scenario in args.scenarios:
        config = dict(ippo.DEFAULT_CONFIG)
        steps = config["NUM_ENVS"] * config["NUM_STEPS"] * args.updates
        config["TOTAL_TIMESTEPS"] = steps
        envs = {"raw": ippo.RawEnv(*jaxauv.make(scenario, current=False)),
                "jaxmarl": LogWrapper(auv_marl.make(scenario, current=False))}
        fns, compile_s = {}, {}
        for name, env in envs.items():
            fns[name], compile_s[name] = compiled(env, config)
            jax.block_until_ready(fns[name](jax.random.PRNGKey(1)))  # warm up
        if args.mappo:
            fns["mappo"], compile_s["mappo"] = mappo_chunk(scenario, config, args.updates)
        times = {name: [] for name in fns}
        for r in range(args.repeats):
            for name in fns:
                times[name].append(timing.seconds(fns[name], jax.random.PRNGKey(2 + r))[1])
        median = {name: statistics.median(t) for name, t in times.items()}
        row = {"scenario": scenario, "env_steps": steps, "updates": args.updates,
               "compile_s": compile_s, "run_s": median,
               "env_steps_per_s": {name: steps / t for name, t in median.items()},
               "overhead": median["jaxmarl"] / median["raw"] - 1.0, "runs_s": times}
        if args.mappo:
            row["mappo_ratio"] = median["raw"] / median["mappo"]
        rows.append(row)
        print(f"{scenario}: raw {row['env_steps_per_s']['raw']:9,.0f} env-steps/s, "
              f"through the JaxMARL adapter {row['env_steps_per_s']['jaxmarl']:9,.0f} "
              f"(overhead {100 * row['overhead']:+.1f}%; compile {compile_s['raw']:.0f} s / "
              f"{compile_s['jaxmarl']:.0f} s)", flush=True)
        if args.mappo:
            print(f"{scenario}: jaxauv MAPPO {row['env_steps_per_s']['mappo']:9,.0f} env-steps/s, "
                  f"{row['mappo_ratio']:.2f}x the raw IPPO loop", flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"devices": str(jax.devices()), "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
