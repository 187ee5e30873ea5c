"""Checkpoints of the whole training carry with orbax, and configs read back from JSON.

The carry holds typed PRNG keys, which orbax cannot store: they travel as their raw key data.
A checkpoint is written completely before it becomes the latest (orbax finalizes by renaming),
so a run killed at any moment loses at most the ticks since its last checkpoint. Each step's
folder then gets a list of its files' SHA-256 digests; `restore` checks it and falls back to the
newest intact checkpoint when the latest was damaged (bytes changed, a file cut short or gone).
"""

import dataclasses
import hashlib
import json
import os
import shutil
import sys

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp

from jaxswarm.files import fault_point, write_json_atomically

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
    options = ocp.CheckpointManagerOptions(max_to_keep=KEEP)
    return ocp.CheckpointManager(os.path.abspath(directory), options=options)


# A run over several processes (jaxswarm.distributed) checkpoints each process's own seeds in its
# own folder, with no barrier across the processes. Orbax's writers are built for one checkpoint
# shared by every process: in process I > 0 they wrote the folder's metadata but none of the
# arrays, so that process's checkpoints restored nothing. Such a process writes its step as one
# NumPy archive instead, through the same write-then-rename and digests, and `restore` reads
# both kinds in any number of processes.
ARCHIVE = "carry.npz"


def _save_archive(directory: str, step: int, data: dict) -> None:
    step_dir = os.path.join(directory, str(step))
    partial = f"{step_dir}.partial{os.getpid()}"
    os.makedirs(partial)
    with open(os.path.join(partial, ARCHIVE), "wb") as f:
        np.savez(f, **jax.device_get(data))
        f.flush()
        os.fsync(f.fileno())
    fault_point("checkpoint:archive")
    os.replace(partial, step_dir)
    for old in steps(directory)[KEEP:]:
        shutil.rmtree(os.path.join(directory, str(old)), ignore_errors=True)


def steps(directory: str) -> list[int]:
    """Finished steps (orbax's or archives), newest first."""
    names = os.listdir(directory) if os.path.isdir(directory) else []
    return sorted((int(n) for n in names if n.isdigit()), reverse=True)


DIGESTS = "jaxswarm_sha256.json"  # in each step's folder: {relative path: SHA-256 hex digest}


def _digests(step_dir: str) -> dict:
    digests = {}
    for root, _, files in os.walk(step_dir):
        for name in files:
            path = os.path.join(root, name)
            relative = os.path.relpath(path, step_dir)
            if relative == DIGESTS:
                continue
            with open(path, "rb") as f:
                digests[relative] = hashlib.sha256(f.read()).hexdigest()
    return dict(sorted(digests.items()))


def damage(step_dir: str) -> str | None:
    """What is wrong with a step's folder against its digests, or None when it is intact."""
    try:
        with open(os.path.join(step_dir, DIGESTS)) as f:
            recorded = json.load(f)
    except FileNotFoundError:
        return "its checksum file is missing (the write did not finish)"
    except ValueError:
        return "its checksum file is unreadable"
    found = _digests(step_dir)
    for relative, digest in recorded.items():
        if relative not in found:
            return f"{relative} is missing"
        if found[relative] != digest:
            return f"{relative} does not match its checksum"
    return None


def save(directory: str, step: int, carry) -> None:
    if jax.process_count() > 1:
        os.makedirs(directory, exist_ok=True)
        _save_archive(directory, step, _to_data(carry))
    else:
        manager = _manager(directory)
        manager.save(step, args=ocp.args.StandardSave(_to_data(carry)))
        manager.wait_until_finished()
        manager.close()
    step_dir = os.path.join(directory, str(step))
    fault_point("checkpoint:digests")
    # Written last and atomically: a step without it is one whose write never finished.
    write_json_atomically(os.path.join(step_dir, DIGESTS), _digests(step_dir))


def restore(directory: str, template, report=None):
    """The newest intact checkpoint in `directory`, shaped like `template` (typed keys restored).

    A damaged checkpoint is reported on one line (to stderr, or to `report`) and the one before
    it is tried. Folders written before checksums existed (no step has a checksum file) are
    restored unchecked. Raises FileNotFoundError when there is no checkpoint and ValueError when
    none is intact.
    """
    if report is None:
        report = lambda line: print(line, file=sys.stderr)  # noqa: E731
    if not os.path.isdir(directory):
        raise FileNotFoundError(f"no checkpoint folder {directory}")
    manager = None
    try:
        found = steps(directory)
        if not found:
            raise FileNotFoundError(f"no checkpoint in {directory}")
        checked = any(os.path.exists(os.path.join(directory, str(s), DIGESTS)) for s in found)
        problems = []
        for step in found:
            problem = damage(os.path.join(directory, str(step))) if checked else None
            if problem is None:
                try:
                    archive = os.path.join(directory, str(step), ARCHIVE)
                    if os.path.exists(archive):
                        with np.load(archive) as stored:
                            data = {name: stored[name] for name in stored.files}
                    else:
                        manager = manager or _manager(directory)
                        data = manager.restore(
                            step, args=ocp.args.StandardRestore(_to_data(template))
                        )
                    return _from_data(template, data)
                except Exception as error:  # orbax raises many kinds for a damaged folder
                    first_line = (str(error).splitlines() or [type(error).__name__])[0]
                    problem = f"unreadable: {first_line[:200]}"
            problems.append(f"{step}: {problem}")
            report(
                f"warning: checkpoint {directory}/{step} is damaged ({problem}); "
                "trying an older one"
            )
        raise ValueError(f"no intact checkpoint in {directory} ({'; '.join(problems)})")
    finally:
        if manager is not None:
            manager.close()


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
