"""Checkpoints of the whole training carry with orbax, and configs read back from JSON.

The carry holds typed PRNG keys, which orbax cannot store: they travel as their raw key data.
A checkpoint is written completely before it becomes the latest (orbax finalizes by renaming),
so a run killed at any moment loses at most the ticks since its last checkpoint.
"""

import dataclasses
import os

import jax
import jax.numpy as jnp
import orbax.checkpoint as ocp

KEEP = 2


def _is_key(x):
    return isinstance(x, jax.Array) and jnp.issubdtype(x.dtype, jax.dtypes.prng_key)


def _to_data(tree) -> dict:
    """Leaves by position, keys as raw data, empty arrays left out (orbax refuses them)."""
    leaves = jax.tree.leaves(tree)
    return {
        str(i): jax.random.key_data(x) if _is_key(x) else x
        for i, x in enumerate(leaves)
        if not (hasattr(x, "size") and x.size == 0)
    }


def _from_data(template, data: dict):
    leaves, treedef = jax.tree.flatten(template)
    restored = []
    for i, t in enumerate(leaves):
        if str(i) not in data:
            restored.append(t)
        elif _is_key(t):
            restored.append(jax.random.wrap_key_data(data[str(i)], impl=jax.random.key_impl(t)))
        else:
            restored.append(data[str(i)])
    return jax.tree.unflatten(treedef, restored)


def _manager(directory):
    return ocp.CheckpointManager(
        os.path.abspath(directory), options=ocp.CheckpointManagerOptions(max_to_keep=KEEP)
    )


def save(directory: str, step: int, carry) -> None:
    manager = _manager(directory)
    manager.save(step, args=ocp.args.StandardSave(_to_data(carry)))
    manager.wait_until_finished()
    manager.close()


def restore(directory: str, template):
    """The latest checkpoint in `directory`, shaped like `template` (typed keys restored)."""
    if not os.path.isdir(directory):
        raise FileNotFoundError(f"no checkpoint folder {directory}")
    manager = _manager(directory)
    step = manager.latest_step()
    if step is None:
        raise FileNotFoundError(f"no checkpoint in {directory}")
    try:
        data = manager.restore(step, args=ocp.args.StandardRestore(_to_data(template)))
    except Exception as error:  # orbax raises many kinds for a damaged or foreign folder
        raise ValueError(f"checkpoint {directory}/{step} is unreadable: {error}") from None
    finally:
        manager.close()
    return _from_data(template, data)


def config_from_dict(cls, values: dict):
    """Rebuilds a nested frozen config dataclass from `dataclasses.asdict` output."""
    default = cls()
    fields = {}
    for field in dataclasses.fields(cls):
        if field.name not in values:
            continue
        value = values[field.name]
        current = getattr(default, field.name)
        if dataclasses.is_dataclass(current):
            value = config_from_dict(type(current), value)
        elif isinstance(current, tuple) and isinstance(value, list):
            value = tuple(value)
        fields[field.name] = value
    return cls(**fields)
