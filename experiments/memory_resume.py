"""Peak memory of a sweep that checkpoints and resumes: DSBM (or ``--algo``) on 12v4 at the
``small`` budget with ``--members`` members, shortened to 2 chunks of 2 iterations. The replay
buffers are allocated whole, so the peak is the full sweep's; ``--phase stop`` trains chunk 1
and checkpoints, ``--phase resume`` restores that checkpoint and trains chunk 2. Run each phase
under ``/usr/bin/time -v`` (its "Maximum resident set size"):

    /usr/bin/time -v .venv/bin/python experiments/memory_resume.py --members 16 --phase stop
    /usr/bin/time -v .venv/bin/python experiments/memory_resume.py --members 16 --phase resume
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import jax

from jaxauv import training
from jaxauv.config import ALGORITHMS, SweepConfig, budget


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="dsbm", choices=ALGORITHMS)
    parser.add_argument("--scenario", default="12v4")
    parser.add_argument("--members", type=int, default=8)
    parser.add_argument("--phase", choices=("stop", "resume"), required=True)
    parser.add_argument("--out", type=Path, default=None,
                        help="run directory (default runs/memory_<algo>_<scenario>_<members>)")
    parser.add_argument("--cpu-devices", type=int, default=2)
    args = parser.parse_args()
    jax.config.update("jax_num_cpu_devices", args.cpu_devices)
    out = args.out or Path(f"runs/memory_{args.algo}_{args.scenario}_{args.members}")
    cfg = budget("small", algo=args.algo, scenario=args.scenario,
                 sweep=SweepConfig(seeds=args.members))
    cfg = dataclasses.replace(cfg, total_steps=4 * cfg.update_every, chunks=2)
    started = time.perf_counter()
    training.run(cfg, out=out, progress=False, stop_after=1 if args.phase == "stop" else None,
              resume=args.phase == "resume")
    print(f"{args.phase}: {args.members} members of {args.algo} {args.scenario}, "
          f"{time.perf_counter() - started:.1f} s; checkpoints in {out}")


if __name__ == "__main__":
    main()
