"""Orbax checkpoints of the full training carry (plus the metrics recorded so far).

A checkpoint step is the number of chunks completed. ``restore`` takes the live carry as the
target, so arrays come back with its shapes, dtypes and shardings, bit for bit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp


def _manager(directory: Path) -> ocp.CheckpointManager:
    options = ocp.CheckpointManagerOptions(max_to_keep=2, create=True)
    return ocp.CheckpointManager(Path(directory).absolute(), options=options)


def save(directory: Path, step: int, carry: Any, metrics: dict[str, np.ndarray]) -> None:
    """Write checkpoint ``step`` (chunks done) of ``carry`` and ``metrics``; blocks until done."""
    with _manager(directory) as manager:
        manager.save(step, args=ocp.args.StandardSave({"carry": carry, "metrics": metrics}))
        manager.wait_until_finished()


def restore(directory: Path, carry: Any, metrics: dict[str, np.ndarray]
            ) -> tuple[int, Any, dict[str, np.ndarray]] | None:
    """The latest checkpoint as ``(step, carry, metrics)``, shaped like the given templates;
    ``None`` when ``directory`` holds none."""
    if not Path(directory).exists():
        return None
    with _manager(directory) as manager:
        step = manager.latest_step()
        if step is None:
            return None
        target = jax.tree.map(ocp.utils.to_shape_dtype_struct, {"carry": carry,
                                                                "metrics": metrics})
        try:
            tree = manager.restore(step, args=ocp.args.StandardRestore(target))
        except ValueError as err:
            raise ValueError(
                f"the checkpoint in {directory} does not match this run's training state (its "
                "structure differs: written by another jaxauv version or config); resume it with "
                "the version that wrote it, or start a fresh run in another output directory"
            ) from err
    return step, tree["carry"], {k: np.asarray(v) for k, v in tree["metrics"].items()}
