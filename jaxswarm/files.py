"""Result files written so that a crash or a full disk never leaves half a file.

Everything a run writes goes to a temporary file beside its target, is flushed to disk, and is
then renamed over the target: readers see the old file or the new one, never a mixture.
"""

import json
import os
import signal

# Fault injection for the tests: JAXSWARM_FAULT=<point> kills the process with SIGKILL when it
# reaches that point, e.g. "write:eval.json" (the new file written, not yet renamed) or
# "checkpoint:digests" (orbax's step committed, its checksums not yet written).
FAULT_ENV = "JAXSWARM_FAULT"


def fault_point(name: str) -> None:
    if os.environ.get(FAULT_ENV) == name:
        os.kill(os.getpid(), signal.SIGKILL)


def write_text_atomically(path: str, text: str) -> None:
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        with open(tmp, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        fault_point(f"write:{os.path.basename(path)}")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def write_json_atomically(path: str, record) -> None:
    # Serialised before the file is opened: a value that cannot be written leaves nothing behind.
    write_text_atomically(path, json.dumps(record, indent=2, default=str))


def write_lines_atomically(path: str, records) -> None:
    """A JSON-lines file of `records`, one per line, replacing `path` whole."""
    write_text_atomically(path, "".join(json.dumps(r) + "\n" for r in records))


def save_figure_atomically(fig, path: str, dpi: int = 110) -> None:
    """A matplotlib figure saved beside `path` (same extension, so the same format), then
    renamed over it."""
    root, extension = os.path.splitext(path)
    tmp = f"{root}.tmp{os.getpid()}{extension}"
    try:
        fig.savefig(tmp, dpi=dpi)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def why_not_writable(folder: str) -> str | None:
    """None when `folder` exists, or could be made, and takes a new file; else why not."""
    try:
        os.makedirs(folder, exist_ok=True)
        probe = os.path.join(folder, f".write-test-{os.getpid()}")
        with open(probe, "w"):
            pass
        os.remove(probe)
    except OSError as error:
        return error.strerror or str(error)
    return None
