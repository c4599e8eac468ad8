"""Orbax checkpoints of the full training carry (plus the metrics recorded so far).

A checkpoint step is the number of chunks completed. ``restore`` takes the live carry (or its
``jax.ShapeDtypeStruct`` template) as the target, so arrays come back with its shapes, dtypes
and shardings, bit for bit.

Large arrays (a sweep's replay buffers: one leaf of a 16-member 12v4 sweep holds 12.8 GB) are
written apart from orbax, one slice along their leading (member) axis per file, in
``<directory>-arrays/<step>/``. Orbax restores an array through a second copy of its size, so a
resumed sweep would need twice its buffers' memory; read slice by slice into the target, a
restore needs one slice more than the carry itself. The folder of step ``k`` is complete before
orbax commits step ``k`` and is removed only after a newer step is committed, so the latest
committed step always has its arrays.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp
from jax.sharding import SingleDeviceSharding

#: arrays of at least this many bytes are written apart, piece by piece (see the module doc)
APART_BYTES = 256 * 2**20
#: the most bytes of one piece: a row (one member) is cut along its second axis into pieces of
#: about this size, so that writing or reading one needs little memory beside the array
PIECE_BYTES = 64 * 2**20
MANIFEST = "manifest.json"


def _manager(directory: Path) -> ocp.CheckpointManager:
    # one checkpoint on disk: orbax commits a new one atomically before deleting the old, so a
    # crash mid-save keeps the previous one (a sweep's carry, replay buffers included, is large)
    options = ocp.CheckpointManagerOptions(max_to_keep=1, create=True)
    return ocp.CheckpointManager(Path(directory).absolute(), options=options)


def save(directory: Path, step: int, carry: Any, metrics: dict[str, np.ndarray],
         apart_bytes: int = APART_BYTES) -> None:
    """Write checkpoint ``step`` (chunks done) of ``carry`` and ``metrics``; blocks until done.
    Leaves of at least ``apart_bytes`` bytes that this process holds whole, split (if at all)
    along their leading axis only, are written apart, in pieces of about :data:`PIECE_BYTES`."""
    directory = Path(directory)
    tree = {"carry": carry, "metrics": metrics}
    apart = [(path, leaf) for path, leaf in _flat(tree)
             if isinstance(leaf, jax.Array) and leaf.ndim >= 1 and leaf.nbytes >= apart_bytes
             and _split_by_rows(leaf)]
    folder = _arrays_dir(directory, step)
    if apart:
        _write_apart(folder, apart)
    kept = _with_placeholders(tree, {path for path, _ in apart})
    with _manager(directory) as manager:
        manager.save(step, args=ocp.args.StandardSave(kept))
        manager.wait_until_finished()
    for old in _arrays_dir(directory, 0).parent.glob("*"):  # every other step's arrays
        if old.name != str(step) or not apart:
            shutil.rmtree(old, ignore_errors=True)


def release(directory: Path, prefixes: list[tuple[str, ...]]) -> int:
    """Delete, from the latest checkpoint, the arrays written apart under the key paths
    ``prefixes`` (e.g. ``("carry", "algo", "buffer")``: a finished run's replay buffers, only
    needed to continue training); return the bytes freed. The checkpoint can still be read with
    :func:`restore_without` skipping them (evaluation, plots); :func:`restore` refuses it."""
    with _manager(directory) as manager:
        step = manager.latest_step()
    if step is None:
        return 0
    folder = _arrays_dir(directory, step)
    entries = list(_manifest(directory, step).values())
    freed = 0
    for entry in entries:
        if entry.get("released") or not any(
                tuple(entry["path"][:len(p)]) == tuple(p) for p in prefixes):
            continue
        for piece in folder.glob(f"{entry['file']}.*.npy"):
            freed += piece.stat().st_size
            piece.unlink()
        entry["released"] = True
    if freed:
        (folder / MANIFEST).write_text(json.dumps(entries))
    return freed


def _refuse_released(directory: Path, apart: dict[tuple[str, ...], dict]) -> None:
    released = ["/".join(path) for path, entry in apart.items() if entry.get("released")]
    if released:
        raise ValueError(f"the checkpoint in {directory} no longer holds {', '.join(released)} "
                         "(released when its run finished, to save disk): it can be evaluated "
                         "and plotted, but not resumed")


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
        full = {"carry": carry, "metrics": metrics}
        apart = _manifest(directory, step)
        _refuse_released(directory, apart)
        template = _with_placeholders(full, set(apart))
        target = jax.tree.map(ocp.utils.to_shape_dtype_struct, template)
        try:
            tree = manager.restore(step, args=ocp.args.StandardRestore(target))
        except ValueError as err:
            # the same leaves under a tree that differs only by empty nodes (e.g. an optional
            # field added as None since it was written) restore leaf by leaf
            try:
                tree = _restore_paths(directory, step, template, [], exact=True)
            except (ValueError, KeyError):
                raise ValueError(
                    f"the checkpoint in {directory} does not match this run's training state "
                    "(its structure differs: written by another jaxauv version or config); "
                    "resume it with the version that wrote it, or start a fresh run in another "
                    "output directory") from err
    tree = _read_apart(_arrays_dir(directory, step), full, tree, apart)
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
    full = {"carry": carry}
    apart = {path: entry for path, entry in _manifest(directory, step).items()
             if path[0] == "carry" and not any(path[:len(p)] == p for p in skip)}
    _refuse_released(directory, apart)
    tree = _restore_paths(directory, step, _with_placeholders(full, set(apart)), skip)
    return _read_apart(_arrays_dir(directory, step), full, tree, apart)["carry"]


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


# ------------------------------------------------------------------------------ arrays apart
def _arrays_dir(directory: Path, step: int) -> Path:
    directory = Path(directory).absolute()
    return directory.parent / f"{directory.name}-arrays" / str(step)


def _flat(tree: Any) -> list[tuple[tuple[str, ...], Any]]:
    """``(key path as strings, leaf)`` for every leaf, orbax's naming."""
    return [(tuple(_key_name(k) for k in path), leaf)
            for path, leaf in jax.tree_util.tree_flatten_with_path(tree)[0]]


def _with_placeholders(tree: Any, paths: set[tuple[str, ...]]) -> Any:
    """``tree`` with a 0-d numpy placeholder of the same dtype at each of ``paths``."""
    flat, treedef = jax.tree_util.tree_flatten_with_path(tree)
    return jax.tree.unflatten(treedef, [
        np.zeros((), leaf.dtype) if tuple(_key_name(k) for k in path) in paths else leaf
        for path, leaf in flat])


def _split_by_rows(leaf: jax.Array) -> bool:
    """Whether this process holds every row of ``leaf`` whole, each on some device (a sweep's
    member-sharded arrays), so that rows can be written and read one at a time."""
    return leaf.is_fully_addressable and all(
        shard.data.shape[1:] == leaf.shape[1:] for shard in leaf.addressable_shards)


def _piece_rows(shape: tuple[int, ...], itemsize: int) -> int:
    """How many entries along the second axis one piece of a row holds."""
    if len(shape) < 2:
        return 1
    per_entry = itemsize * int(np.prod(shape[2:], dtype=np.int64))
    return max(1, min(shape[1], PIECE_BYTES // max(per_entry, 1)))


def _pieces(shape: tuple[int, ...], itemsize: int) -> list[tuple[int, int]]:
    """``(start, stop)`` along the second axis of each piece of a row (one piece for 1-D)."""
    if len(shape) < 2:
        return [(0, 1)]
    step = _piece_rows(shape, itemsize)
    return [(start, min(start + step, shape[1])) for start in range(0, shape[1], step)]


def _write_apart(folder: Path, leaves: list[tuple[tuple[str, ...], jax.Array]]) -> None:
    """Each leaf as ``.npy`` pieces (rows along the leading axis, each cut along the second),
    taken from the device that holds them, and a manifest; the folder appears complete
    (renamed from a partial one) or not at all."""
    partial = folder.with_name(folder.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    entries = []
    for number, (path, leaf) in enumerate(leaves):
        pieces = _pieces(leaf.shape, leaf.dtype.itemsize)
        written = set()
        for shard in leaf.addressable_shards:
            first = (shard.index[0].start or 0) if shard.index else 0
            for row in range(shard.data.shape[0]):
                if first + row in written:  # a replicated row is written once
                    continue
                for k, (start, stop) in enumerate(pieces):
                    piece = shard.data[row] if leaf.ndim < 2 else shard.data[row, start:stop]
                    np.save(partial / f"{number}.{first + row}.{k}.npy", np.asarray(piece))
                written.add(first + row)
        entries.append({"path": list(path), "file": str(number), "shape": list(leaf.shape),
                        "dtype": str(leaf.dtype)})
    (partial / MANIFEST).write_text(json.dumps(entries))
    shutil.rmtree(folder, ignore_errors=True)
    partial.rename(folder)


def _manifest(directory: Path, step: int) -> dict[tuple[str, ...], dict]:
    """The leaves of checkpoint ``step`` written apart, by key path (none for a checkpoint
    without arrays apart)."""
    path = _arrays_dir(directory, step) / MANIFEST
    if not path.exists():
        return {}
    return {tuple(e["path"]): e for e in json.loads(path.read_text())}


def _set_piece(array: jax.Array, piece: jax.Array, row: jax.Array, start: jax.Array
               ) -> jax.Array:
    """``array[row, start:start + len(piece)] = piece`` (``array[row] = piece`` for 1-D rows)."""
    if array.ndim < 2:
        return array.at[row].set(piece)
    return jax.lax.dynamic_update_slice(
        array, piece[None], (row, start, *([0] * (array.ndim - 2))))


#: writes one piece into a donated single-device array: in place, no second copy of the array
_set_piece_in_place = jax.jit(_set_piece, donate_argnums=0)


def _zeros_on(device: Any, shape: tuple[int, ...], dtype: np.dtype) -> jax.Array:
    """Zeros made on ``device`` itself (no host copy)."""
    return jax.jit(lambda: jnp.zeros(shape, dtype), out_shardings=SingleDeviceSharding(device))()


def _read_rows(folder: Path, entry: dict, like: Any) -> jax.Array | np.ndarray:
    """The leaf of manifest ``entry``, placed like the template ``like``: each device's part
    (rows along the leading axis) is filled piece by piece in place, then the parts are joined
    without a copy; a template without a sharding gives a numpy array."""
    shape, dtype = tuple(like.shape), np.dtype(like.dtype)
    pieces = _pieces(shape, dtype.itemsize)

    def piece(i: int, k: int) -> np.ndarray:
        return np.load(folder / f"{entry['file']}.{i}.{k}.npy")

    sharding = getattr(like, "sharding", None)
    if sharding is None:
        out = np.empty(shape, dtype)
        for i in range(shape[0]):
            for k, (start, stop) in enumerate(pieces):
                if len(shape) < 2:
                    out[i] = piece(i, k)
                else:
                    out[i, start:stop] = piece(i, k)
        return out
    parts = []
    for device, index in sharding.addressable_devices_indices_map(shape).items():
        rows = range(*index[0].indices(shape[0]))
        part = _zeros_on(device, (len(rows), *shape[1:]), dtype)
        for local, i in enumerate(rows):
            for k, (start, _) in enumerate(pieces):
                part = _set_piece_in_place(part, piece(i, k), np.int32(local), np.int32(start))
        parts.append(part)
    return jax.make_array_from_single_device_arrays(shape, sharding, parts)


def _read_apart(folder: Path, template: Any, tree: Any, apart: dict[tuple[str, ...], dict]
                ) -> Any:
    """``tree`` (restored with placeholders) with the leaves written apart read back, shaped,
    typed and placed like ``template``'s."""
    if not apart:
        return tree
    wanted = dict(_flat(template))
    flat, treedef = jax.tree_util.tree_flatten_with_path(tree)
    leaves = []
    for path, leaf in flat:
        key = tuple(_key_name(k) for k in path)
        if key in apart:
            entry, like = apart[key], wanted[key]
            if tuple(entry["shape"]) != tuple(like.shape) or entry["dtype"] != str(like.dtype):
                raise ValueError(f"the checkpoint's {'/'.join(key)} is {entry['dtype']}"
                                 f"{entry['shape']}, the run's {like.dtype}{list(like.shape)}")
            leaf = _read_rows(folder, entry, like)
        leaves.append(leaf)
    return jax.tree.unflatten(treedef, leaves)
