"""Multi-process sweeps: the members of one sweep spread over several JAX processes (hosts).

JAX's multi-controller model: the same ``jaxauv train`` runs in every process, each process
drives its own devices, and the sweep's member axis is sharded over all of them
(:func:`jaxauv.training.trainer.member_sharding` over ``jax.devices()``, which lists every process's
devices once :func:`initialize` has run). Members never communicate, so training needs no
collectives; they appear only where results come back to the host (:func:`host_values`) and in
orbax's checkpoint barriers. Each process writes its own members' shards of the checkpoint (a
file system shared by all processes is needed, as for any multi-host orbax checkpoint);
process 0 writes the run's results, for every member.

Launch: one process per host (or per GPU), e.g. on localhost::

    jaxauv train ... --distributed --coordinator localhost:12345 --num-processes 2 --process-id 0
    jaxauv train ... --distributed --coordinator localhost:12345 --num-processes 2 --process-id 1

Under SLURM or Open MPI, ``--distributed`` alone: the coordinator, process count and index are
read from the scheduler's environment (see ``docs/training.md``, "Sweeps over several machines").
"""

from __future__ import annotations

from typing import Any

import jax


def initialize(coordinator: str | None = None, num_processes: int | None = None,
               process_id: int | None = None) -> None:
    """Join a multi-process JAX job (``jax.distributed.initialize``); call before any JAX
    computation. With all three arguments ``None`` the cluster is detected (SLURM, Open MPI).

    Raises:
        ValueError: only some of the three arguments given, or inconsistent values.
    """
    given = [v is not None for v in (coordinator, num_processes, process_id)]
    if any(given) and not all(given):
        raise ValueError("--coordinator, --num-processes and --process-id go together (or give "
                         "none of them, to detect the cluster from SLURM / Open MPI)")
    if num_processes is not None and not 0 <= process_id < num_processes:
        raise ValueError(f"--process-id={process_id} must be in [0, --num-processes="
                         f"{num_processes})")
    # CPU processes exchange the host results (process_allgather) through gloo; accelerators
    # use their own collectives and ignore this option
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator, num_processes, process_id)


def host_values(tree: Any) -> Any:
    """``tree``'s arrays as host numpy arrays, whole: ``jax.device_get`` when this process holds
    every shard, otherwise an all-gather of the shards over the processes (every process then
    has every member's values). For small results (metrics, evaluation episodes), not the
    training carry."""
    if all(leaf.is_fully_addressable for leaf in jax.tree.leaves(tree)):
        return jax.device_get(tree)
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(tree, tiled=True)


def is_writer() -> bool:
    """Whether this process writes the run's files (process 0; the only one without
    :func:`initialize`)."""
    return jax.process_index() == 0
