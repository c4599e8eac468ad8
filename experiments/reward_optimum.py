"""What each reward optimises: the return of a controller that holds 60, 70, ..., 100 m.

The scripted controller (:func:`jaxauv.evaluation.rollout.scripted_policy`) is told to hold distance ``h``
instead of the task's 80 m; the episodes are scored under the shaped reward (the budgets'
precision term), the paper's reward (Eq. 24-30) and the paper's reward without reshaping
(Eq. 29-30 off), on the evaluation keys of seeds 0..7 (16 episodes each), the keys every report
uses. Each row records, per seed, the return per AUV (environment units), the steady-state
tracking accuracy at 80 m and the median distance over the second half. One jitted program:
holds x rewards x seeds x episodes vmapped.

    python experiments/reward_optimum.py --scenario 4v2 --summary-dir results/summary
"""

from __future__ import annotations

import argparse
import itertools
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxauv.config import PRECISION_WEIGHT
from jaxauv.env.scenarios import make as make_env
from jaxauv.evaluation.metrics import evaluation_key, steady_state
from jaxauv.evaluation.rollout import rollout, scripted_policy
from jaxauv.study import summary
from jaxauv.training import provenance

#: the rewards compared: (name, precision weight, reshaping weight)
REWARDS = (("shaped", PRECISION_WEIGHT, 1.0), ("paper", 0.0, 1.0), ("paper_unshaped", 0.0, 0.0))


def measure(scenario: str, holds: list[float], seeds: list[int], episodes: int,
            current: bool = False) -> list[dict]:
    """The rows of the study: per (hold, reward) the per-seed return, accuracy and distance."""
    env, base = make_env(scenario, current=current)
    steps = env.env_config.episode_length
    combos = list(itertools.product(holds, REWARDS))

    def one(hold, precision, reshape, key):
        params = base.replace(w_precision=precision, reshape_weight=reshape)
        policy = scripted_policy(env, params.replace(best_track_distance=hold))
        record = rollout(env, params, policy, key, steps)
        return record["reward"].sum(0).mean(), record["distance"], record["alive"]

    keys = jnp.stack([jax.random.split(evaluation_key(s), episodes) for s in seeds])  # [S, E, 2]
    per_episode = jax.vmap(one, in_axes=(None, None, None, 0))
    per_seed = jax.vmap(per_episode, in_axes=(None, None, None, 0))
    per_combo = jax.jit(jax.vmap(per_seed, in_axes=(0, 0, 0, None)))
    holds_a = jnp.asarray([h for h, _ in combos], jnp.float32)
    precision = jnp.asarray([r[1] for _, r in combos], jnp.float32)
    reshape = jnp.asarray([r[2] for _, r in combos], jnp.float32)
    returns, distance, alive = jax.device_get(per_combo(holds_a, precision, reshape, keys))
    preset = float(base.best_track_distance)
    rows = []
    for c, (hold, (name, _, _)) in enumerate(combos):
        scores = [steady_state(distance[c, s], alive[c, s], preset) for s in range(len(seeds))]
        half = distance.shape[-2] // 2
        held = [float(np.median(distance[c, s][:, half:][alive[c, s][:, half:]]))
                for s in range(len(seeds))]
        rows.append({"hold_m": float(hold), "reward": name, "seeds": list(seeds),
                     "return": [float(v) for v in returns[c].mean(-1)],
                     "accuracy": [float(x["accuracy"]) for x in scores],
                     "median_distance_m": held})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="4v2")
    parser.add_argument("--holds", type=float, nargs="+", default=[60, 70, 80, 90, 100])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--summary-dir", default=str(summary.SUMMARY_DIR))
    args = parser.parse_args()
    started = time.perf_counter()
    rows = measure(args.scenario, args.holds, list(range(args.seeds)), args.episodes)
    env, params = make_env(args.scenario)
    cell = {"kind": "reward", "name": f"reward_optimum_{args.scenario}_current-off",
            **provenance.provenance(provenance.command_line(), time.perf_counter() - started),
            "scenario": args.scenario, "current": False, "episodes": args.episodes,
            "episode_length": env.env_config.episode_length,
            "best_track_distance_m": float(params.best_track_distance),
            "rewards": {name: {"precision_weight": p, "reshape_weight": r}
                        for name, p, r in REWARDS},
            "rows": rows}
    path = summary.write(cell, args.summary_dir)
    for row in rows:
        print(f"hold {row['hold_m']:5.0f} m  {row['reward']:>14}: return "
              f"{np.mean(row['return']):9.1f}  accuracy {100 * np.mean(row['accuracy']):5.1f} %  "
              f"median distance {np.mean(row['median_distance_m']):6.1f} m")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
