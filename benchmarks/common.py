"""What every benchmark records beside its numbers: the device, the versions, the time."""

import datetime
import json
import os
import platform
import sys

import jax

from jaxswarm.devices import host_cpu


def environment_record() -> dict:
    import flax
    import optax

    device = jax.devices()[0]
    return {
        "device": f"{device.platform}:{device.device_kind}",
        "num_devices": jax.device_count(),
        "cpu_count": os.cpu_count(),
        "machine": platform.machine(),
        **host_cpu(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "flax": flax.__version__,
        "optax": optax.__version__,
        "time": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }


def emit(record: dict, path: str | None = None) -> None:
    """Prints one JSON object per line and appends it to `path` when given."""
    line = json.dumps(record)
    print(line, flush=True)
    if path:
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "a") as f:
            f.write(line + "\n")


def first_folder_without(folders, entry: str = "checkpoints/") -> str | None:
    """The first of `folders` that lacks `entry` (checkpoints/, config.json) of a `jaxswarm.run
    --out` folder, after saying so on stderr (the scripts then exit 2); None when none lacks it."""
    for folder in folders:
        if not os.path.exists(os.path.join(folder, entry.rstrip("/"))):
            print(f"error: {folder} has no {entry} (a jaxswarm.run --out folder)", file=sys.stderr)
            return folder
    return None
