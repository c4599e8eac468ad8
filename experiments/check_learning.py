"""Does DSBM learn? 4v2 without current, 8 seeds, the ``small`` budget, against a random policy.

    .venv/bin/python experiments/check_learning.py [--seeds 8] [--out runs/check_learning]

Reports the 8-seed mean (95% t-interval) of the final greedy evaluation episodes' mean
AUV-target distance (m and normalised, 1 km = 1) and mean return per AUV, next to the uniform
random policy's on the same evaluation keys, and the wall time (compile included). Goal: <= 200 m.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from jaxauv import train
from jaxauv.config import SweepConfig, budget
from jaxauv.env.observation import POSITION_SCALE


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--out", default="runs/check_learning")
    args = parser.parse_args()
    cfg = budget("small", scenario="4v2", current=False, sweep=SweepConfig(seeds=args.seeds))
    tick = time.perf_counter()
    results = train.run(cfg, out=args.out)
    wall = time.perf_counter() - tick
    ev = results.evaluation
    report = {"wall_s": wall, "compile_plus_first_chunk_s": results.compile_seconds,
              "seeds": args.seeds, "goal_m": 200.0}
    print(f"\nDSBM 4v2 no current, budget small, {args.seeds} seeds, wall {wall:.0f} s "
          f"(first chunk incl. compile {results.compile_seconds:.0f} s)")
    for label, dist, ret in (("DSBM", ev["distance"], ev["return"]),
                             ("random", ev["random_distance"], ev["random_return"])):
        d, dh = train.t_interval(dist)
        r, rh = train.t_interval(ret)
        report[label] = {"distance_m": [d, dh], "distance_norm": [d / POSITION_SCALE,
                                                                  dh / POSITION_SCALE],
                         "return": [r, rh], "per_seed_distance_m": dist.tolist()}
        print(f"{label:>7}: final distance {d:7.1f} ± {dh:5.1f} m ({d / POSITION_SCALE:.4f} ± "
              f"{dh / POSITION_SCALE:.4f}), return per AUV {r:8.1f} ± {rh:6.1f}")
    verdict = "met" if report["DSBM"]["distance_m"][0] <= 200.0 else "NOT met"
    print(f"goal <= 200 m: {verdict}")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "check_learning.json").write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
