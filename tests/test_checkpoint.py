"""Checkpoints with large arrays written apart (row by row, in pieces): a round trip is bit for
bit, older steps' arrays go, a partial folder never counts, and a restore without the buffer
skips them."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxauv.training import checkpoint


def _carry(offset: float = 0.0) -> dict:
    buffer = jnp.arange(4 * 6 * 3, dtype=jnp.float32).reshape(4, 6, 3) + offset
    return {"algo": {"buffer": {"obs": buffer, "done": jnp.arange(4) % 2 == 1,
                                "count": jnp.arange(4, dtype=jnp.int32) + int(offset)},
                     "params": jnp.ones((4, 2)) * offset}}


def _template(tree):
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=x.sharding),
                        tree)


@pytest.fixture
def small_pieces(monkeypatch):
    # every array of 16 bytes or more is written apart, in pieces of 2 entries of 3 floats
    monkeypatch.setattr(checkpoint, "PIECE_BYTES", 24)
    return 16


def test_arrays_apart_round_trip_bit_for_bit(tmp_path, small_pieces):
    directory = tmp_path / "checkpoints"
    metrics = {"loss": np.arange(6.0, dtype=np.float32).reshape(2, 3)}
    checkpoint.save(directory, 1, _carry(), metrics, apart_bytes=small_pieces)
    checkpoint.save(directory, 2, _carry(1.0), metrics, apart_bytes=small_pieces)
    arrays = tmp_path / "checkpoints-arrays"
    assert [p.name for p in arrays.iterdir()] == ["2"], "only the latest step's arrays stay"
    files = {p.name for p in (arrays / "2").iterdir()}
    written = {tuple(e["path"][-1:]): e["file"]
               for e in json.loads((arrays / "2" / "manifest.json").read_text())}
    # obs [4, 6, 3] float32 in 4 rows x 3 pieces of 2 entries, count and params (16 and 32
    # bytes) in one piece per row; done (4 bytes) stays in orbax
    assert set(written) == {("obs",), ("count",), ("params",)}
    assert {f"{written['obs',]}.{i}.{k}.npy" for i in range(4) for k in range(3)} <= files
    assert f"{written['obs',]}.0.3.npy" not in files
    (arrays / "3.partial").mkdir()  # a save killed while writing its arrays
    step, carry, back = checkpoint.restore(directory, _template(_carry()), metrics)
    assert step == 2
    for got, want in zip(jax.tree.leaves(carry), jax.tree.leaves(_carry(1.0)), strict=True):
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(back["loss"], metrics["loss"])


def test_restore_without_the_buffer_reads_no_buffer_file(tmp_path, small_pieces):
    directory = tmp_path / "checkpoints"
    checkpoint.save(directory, 1, _carry(2.0), {}, apart_bytes=small_pieces)
    folder = tmp_path / "checkpoints-arrays" / "1"
    for entry in json.loads((folder / "manifest.json").read_text()):
        if "buffer" in entry["path"]:  # gone: a restore that read them would fail
            for piece in folder.glob(f"{entry['file']}.*.npy"):
                piece.unlink()
    carry = checkpoint.restore_without(directory, _template(_carry()),
                                       [("carry", "algo", "buffer")])
    np.testing.assert_array_equal(carry["algo"]["params"], _carry(2.0)["algo"]["params"])
    assert carry["algo"]["buffer"]["obs"].shape == (4,)  # zeros, leading axis only


def test_a_template_of_another_shape_is_refused(tmp_path, small_pieces):
    directory = tmp_path / "checkpoints"
    checkpoint.save(directory, 1, _carry(), {}, apart_bytes=small_pieces)
    other = _carry()
    other["algo"]["buffer"]["obs"] = jnp.zeros((4, 5, 3))
    with pytest.raises(ValueError, match="obs"):
        checkpoint.restore(directory, _template(other), {})


def test_a_released_buffer_frees_its_files_and_refuses_a_resume(tmp_path, small_pieces):
    directory = tmp_path / "checkpoints"
    checkpoint.save(directory, 1, _carry(3.0), {}, apart_bytes=small_pieces)
    folder = tmp_path / "checkpoints-arrays" / "1"
    before = {p.name for p in folder.glob("*.npy")}
    # obs [4, 6, 3] and count [4] float32/int32: 4 x 72 + 4 x 4 bytes of pieces (npy headers
    # aside); params stays
    freed = checkpoint.release(directory, [("carry", "algo", "buffer")])
    after = {p.name for p in folder.glob("*.npy")}
    entries = {e["path"][-1]: e for e in json.loads((folder / "manifest.json").read_text())}
    assert freed >= 4 * 72 + 4 * 4 and after < before
    assert all(name.startswith(entries["params"]["file"] + ".") for name in after)
    assert entries["obs"]["released"] and "released" not in entries["params"]
    assert checkpoint.release(directory, [("carry", "algo", "buffer")]) == 0  # already done
    carry = checkpoint.restore_without(directory, _template(_carry()),
                                       [("carry", "algo", "buffer")])
    np.testing.assert_array_equal(carry["algo"]["params"], _carry(3.0)["algo"]["params"])
    with pytest.raises(ValueError, match="not be resumed|but not resumed"):
        checkpoint.restore(directory, _template(_carry()), {})
