"""`make demo`: a random, a pursuit and a scripted episode of 12v4 with current.

Prints a summary and writes under ``results/demo/``: 3D trajectory PNGs of each episode, and for
the scripted controller the three-phase figure with the current slice (Fig. 8 analogue), a GIF
of the episode and its trajectories as CSV.
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import jaxauv
from jaxauv.env import render
from jaxauv.evaluation.rollout import pursuit_policy, random_policy, rollout, scripted_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="12v4", choices=sorted(jaxauv.SCENARIOS))
    parser.add_argument("--current", default="on", choices=["on", "off"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="results/demo")
    args = parser.parse_args()

    env, params = jaxauv.make(args.scenario, current=args.current == "on")
    cfg = env.env_config
    print(f"{args.scenario}: {env.num_agents} AUVs, {env.num_targets} targets, current="
          f"{cfg.current}, {cfg.episode_length} decisions x {cfg.decision_dt:.1f} s "
          f"({cfg.episode_length * cfg.decision_dt / 60:.0f} min), obs_dim={env.obs_dim}")
    key = jax.random.PRNGKey(args.seed)
    policies = (("random", random_policy(env)), ("pursuit", pursuit_policy(env)),
                ("scripted", scripted_policy(env, params)))
    for name, policy in policies:
        run = jax.jit(lambda k, p=policy: rollout(env, params, p, k))
        start = time.perf_counter()
        traj = jax.block_until_ready(run(key))
        seconds = time.perf_counter() - start
        dist = np.asarray(traj["distance"])
        energy = np.asarray(traj["energy"])
        ret = np.asarray(traj["reward"]).sum(0)
        sizes = np.bincount(np.asarray(traj["initial_assignment"]), minlength=env.num_targets)
        print(f"\n[{name} policy] episode in {seconds:.2f} s (incl. compile)")
        print(f"  formation sizes: {sizes.tolist()}")
        start_distance = np.asarray(traj["initial_distance"])
        print(f"  mean AUV-target distance: start {start_distance.mean():7.1f} m, "
              f"middle {dist[len(dist) // 2].mean():7.1f} m, end {dist[-1].mean():7.1f} m")
        print(f"  mean episode return per AUV: {ret.mean():9.1f}")
        print(f"  remaining system energy at the end: {energy[-1].sum() / 1e3:8.1f} kJ")
        title = f"{args.scenario}, current {cfg.current}, {name} policy"
        path = render.plot_trajectories_3d(
            traj, f"{args.out}/trajectory_{args.scenario}_{name}.png", title=title)
        print(f"  3D trajectories: {path}")
    # the scripted episode in three phases with the current, animated, and as CSV
    sampler = render.episode_current_sampler(env, params, jax.random.split(key)[0]) \
        if cfg.current != "none" else None
    stem = f"{args.out}/{args.scenario}_scripted"
    written = [render.plot_phases_3d(traj, f"{stem}_phases.png", current=sampler,
                                     dt=cfg.decision_dt, title=title),
               *render.animate_episode(traj, f"{stem}.gif", dt=cfg.decision_dt, title=title),
               render.export_csv(traj, f"{stem}_trajectories.csv", dt=cfg.decision_dt)]
    print("\n" + "\n".join(f"wrote {p}" for p in written))


if __name__ == "__main__":
    main()
