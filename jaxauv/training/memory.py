"""How much host memory a sweep's state takes, and whether it fits this machine.

A sweep carries every member's replay buffer (or rollout) for the whole run, so its state grows
with members x buffer size x the scenario's observation size: a 32-member tuning sweep of
12v4 holds tens of GiB. These functions size it from shapes alone (no array is built), so a
run that cannot fit is refused before it compiles, and a tuning splits its grid into runs that
fit (:func:`jaxauv.study.tune.grid_groups`).
"""

from __future__ import annotations

import os
from typing import Any

import jax
import numpy as np

from jaxauv.config import TrainConfig

#: the share of this machine's memory a tuning run's state may take when a tuning splits its
#: grid by memory: a run's peak resident memory is its state plus the compiled program, the
#: chunk's outputs and the evaluation, 1.2-1.5x the state for the 8-seed 12v4 reports of
#: ``results/summary`` (state 6.1 GiB, peak 7.4-9.1 GiB)
TUNING_MEMORY_SHARE = 0.6


def physical_memory_bytes() -> int:
    """This machine's physical memory in bytes (``sysconf``)."""
    return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))


def tree_bytes(tree: Any) -> int:
    """Bytes of a pytree of arrays or ``jax.ShapeDtypeStruct`` leaves."""
    return int(sum(np.prod(leaf.shape, dtype=np.int64) * np.dtype(leaf.dtype).itemsize
                   for leaf in jax.tree.leaves(tree)))


def sweep_state_bytes(cfg: TrainConfig) -> int:
    """Bytes of the state a sweep of ``cfg`` carries from chunk to chunk (every member's
    networks, optimisers and replay buffer), from its shapes: nothing is allocated or
    compiled."""
    from jaxauv.training.trainer import compiled_sweep, sweep_members

    fns = compiled_sweep(cfg, shard=False)
    _, keys, hp = sweep_members(cfg)
    return tree_bytes(jax.eval_shape(fns.init, keys, hp))


def check_fits(state_bytes: int, members: int, available: int | None = None) -> None:
    """Refuse (``ValueError``) a CPU sweep whose state alone is larger than this machine's
    memory (``available`` bytes; default :func:`physical_memory_bytes`): it would be killed
    for memory after compiling, or swap for hours."""
    available = physical_memory_bytes() if available is None else available
    if state_bytes <= available:
        return
    raise ValueError(
        f"this sweep's state is {state_bytes / 2**30:.1f} GiB ({members} members' networks and "
        f"replay buffers), more than this machine's {available / 2**30:.1f} GiB of memory: run "
        f"fewer members at once (fewer seeds or hyperparameter values; `jaxauv tune` splits its "
        f"grid with --max-members) or a smaller buffer_size")
