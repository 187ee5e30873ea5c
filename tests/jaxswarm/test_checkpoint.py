"""Checkpoints detect damage: changed bytes, cut files and lost files send the restore to the
newest intact step; with none intact it refuses."""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm import checkpoint, files


def _carry(value):
    # Random (incompressible) and large enough that a step's largest file is the array data:
    # a flipped byte there changes a number and breaks no format.
    noise = jax.random.uniform(jax.random.key(9), (200_000,), minval=0.0, maxval=0.5)
    return {"x": jnp.floor(value) + noise, "key": jax.random.key(int(value))}


def _saved(tmp_path):
    directory = str(tmp_path / "checkpoints")
    for step in (1, 2):
        checkpoint.save(directory, step, _carry(float(step)))
    return directory


def _largest_file(step_dir):
    files = [os.path.join(r, f) for r, _, fs in os.walk(step_dir) for f in fs]
    files = [f for f in files if not f.endswith(checkpoint.DIGESTS)]
    return max(files, key=os.path.getsize)


def _flip_bytes(path):
    with open(path, "r+b") as f:
        data = bytearray(f.read())
        middle = len(data) // 2
        data[middle : middle + 8] = bytes(255 - b for b in data[middle : middle + 8])
        f.seek(0)
        f.write(data)


def _truncate(path):
    with open(path, "r+b") as f:
        f.truncate(os.path.getsize(path) // 2)


def _restored_value(directory, lines):
    restored = checkpoint.restore(directory, _carry(0.0), report=lines.append)
    return float(jnp.floor(restored["x"][0]))


def test_an_intact_latest_checkpoint_is_restored_without_a_word(tmp_path):
    directory = _saved(tmp_path)
    lines = []
    restored = checkpoint.restore(directory, _carry(0.0), report=lines.append)
    np.testing.assert_array_equal(restored["x"], _carry(2.0)["x"])  # every value
    np.testing.assert_array_equal(
        jax.random.key_data(restored["key"]), jax.random.key_data(_carry(2.0)["key"])
    )
    assert lines == []


@pytest.mark.parametrize(
    "harm", [_flip_bytes, _truncate, os.remove], ids=["flipped", "truncated", "deleted"]
)
def test_a_damaged_latest_checkpoint_falls_back_to_the_one_before(tmp_path, harm):
    directory = _saved(tmp_path)
    harm(_largest_file(os.path.join(directory, "2")))
    lines = []
    assert _restored_value(directory, lines) == 1.0
    assert len(lines) == 1 and f"{directory}/2 is damaged" in lines[0]


def test_an_unfinished_write_without_its_checksum_file_is_not_trusted(tmp_path):
    directory = _saved(tmp_path)
    os.remove(os.path.join(directory, "2", checkpoint.DIGESTS))
    lines = []
    assert _restored_value(directory, lines) == 1.0
    assert "checksum file is missing" in lines[0]


def test_with_no_intact_checkpoint_it_refuses_and_names_each_problem(tmp_path):
    directory = _saved(tmp_path)
    _flip_bytes(_largest_file(os.path.join(directory, "2")))
    _truncate(_largest_file(os.path.join(directory, "1")))
    lines = []
    with pytest.raises(ValueError, match="no intact checkpoint") as error:
        checkpoint.restore(directory, _carry(0.0), report=lines.append)
    assert "2: " in str(error.value) and "1: " in str(error.value)
    assert len(lines) == 2


def test_atomic_json_write_leaves_the_old_file_when_the_write_fails(tmp_path):
    path = str(tmp_path / "eval.json")
    files.write_json_atomically(path, {"success_rate": 0.5})
    with pytest.raises(TypeError):
        files.write_json_atomically(path, {"bad": object.__new__(_Unserialisable)})
    with open(path) as f:
        assert f.read().strip().endswith("}")
    assert sorted(os.listdir(tmp_path)) == ["eval.json"]  # no temporary file left behind


class _Unserialisable:
    def __str__(self):
        raise TypeError("cannot write this")
