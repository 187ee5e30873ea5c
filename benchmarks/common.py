"""What every benchmark records beside its numbers: the device, the versions, the time."""

import datetime
import json
import os
import platform

import jax


def environment_record() -> dict:
    import flax
    import optax

    device = jax.devices()[0]
    return {
        "device": f"{device.platform}:{device.device_kind}",
        "num_devices": jax.device_count(),
        "cpu_count": os.cpu_count(),
        "machine": platform.machine(),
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
