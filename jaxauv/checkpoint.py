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
    # one checkpoint on disk: orbax commits a new one atomically before deleting the old, so a
    # crash mid-save keeps the previous one (a sweep's carry, replay buffers included, is large)
    options = ocp.CheckpointManagerOptions(max_to_keep=1, create=True)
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
            # the same leaves under a tree that differs only by empty nodes (e.g. an optional
            # field added as None since it was written) restore leaf by leaf
            try:
                tree = _restore_paths(directory, step, {"carry": carry, "metrics": metrics}, [],
                                      exact=True)
            except (ValueError, KeyError):
                raise ValueError(
                    f"the checkpoint in {directory} does not match this run's training state "
                    "(its structure differs: written by another jaxauv version or config); "
                    "resume it with the version that wrote it, or start a fresh run in another "
                    "output directory") from err
    return step, tree["carry"], {k: np.asarray(v) for k, v in tree["metrics"].items()}


def restore_without(directory: Path, carry: Any, skip: list[tuple[str, ...]]) -> Any:
    """The latest checkpoint's carry, shaped like the template ``carry``, without reading the
    subtrees at the key paths ``skip`` (e.g. ``("carry", "algo", "buffer")``; absent paths are
    ignored): their leaves come back as zeros with only the leading (member) axis. Raises
    ``ValueError`` when ``directory`` holds no checkpoint."""
    with _manager(directory) as manager:
        step = manager.latest_step()
    if step is None:
        raise ValueError(f"{directory} holds no checkpoint to restore")
    return _restore_paths(directory, step, {"carry": carry}, skip)["carry"]


def _restore_paths(directory: Path, step: int, tree: dict, skip: list[tuple[str, ...]],
                   exact: bool = False) -> dict:
    """Checkpoint ``step``'s leaves into the template ``tree`` matched by key path (orbax's
    partial restore), except the subtrees at ``skip``, which come back as zeros ``[M]``.
    Templates with a sharding restore as arrays on it, others as numpy arrays. With ``exact``
    the checkpoint must hold exactly the template's leaves (``ValueError`` otherwise)."""
    path = Path(directory).absolute() / str(step) / "default"
    saved = ocp.tree.serialize_tree(tree, keep_empty_nodes=True)
    kept = ocp.tree.to_flat_dict(saved)
    if exact:
        on_disk = ocp.PyTreeCheckpointer().metadata(path)
        on_disk = getattr(getattr(on_disk, "item_metadata", on_disk), "tree", on_disk)
        stored = {k for k, v in ocp.tree.to_flat_dict(dict(on_disk)).items() if v is not None}
        if stored != {k for k, v in kept.items() if v is not None}:
            raise ValueError(f"the checkpoint's leaves differ from the template's: "
                             f"{sorted(stored ^ set(kept))[:4]}")
    dropped = {path: leaf for path, leaf in kept.items()
               if any(path[:len(prefix)] == prefix for prefix in skip)}
    wanted = saved
    for prefix in skip:  # drop the skipped subtrees (dict levels) from a copy of the tree
        wanted = _without(wanted, prefix)
    restore_args = jax.tree.map(
        lambda x: ocp.ArrayRestoreArgs(sharding=x.sharding) if getattr(x, "sharding", None)
        else ocp.RestoreArgs(restore_type=np.ndarray), wanted)
    item = jax.tree.map(ocp.utils.to_shape_dtype_struct, wanted)
    restored = ocp.PyTreeCheckpointer().restore(path, args=ocp.args.PyTreeRestore(
        item=item, restore_args=restore_args, partial_restore=True))
    flat = ocp.tree.to_flat_dict(restored)
    flat.update({p: np.zeros(leaf.shape[:1], leaf.dtype) for p, leaf in dropped.items()})
    # orbax names a leaf by its key path (attribute, dict key or index, as strings)
    paths, treedef = jax.tree_util.tree_flatten_with_path(tree)
    return jax.tree.unflatten(treedef, [flat[tuple(_key_name(k) for k in path)]
                                        for path, _ in paths])


def _key_name(key: Any) -> str:
    for attribute in ("name", "key", "idx"):  # GetAttrKey, DictKey, SequenceKey
        if hasattr(key, attribute):
            return str(getattr(key, attribute))
    raise TypeError(f"unexpected pytree key {key!r}")


def _without(tree: dict, path: tuple[str, ...]) -> dict:
    """A copy of the nested dict ``tree`` without the entry at ``path`` (if there is one)."""
    if not isinstance(tree, dict) or path[0] not in tree:
        return tree
    if len(path) == 1:
        return {k: v for k, v in tree.items() if k != path[0]}
    return {**tree, path[0]: _without(tree[path[0]], path[1:])}
