import fcntl
import os

import pytest

from .tiny_runs import run_tiny


@pytest.fixture(scope="session")
def tiny_run_alone(tmp_path_factory):
    """The folder of TINY_RUN on one device in one process: what the device and process tests
    compare against. Made once per test session, even when pytest-xdist's workers share it:
    they share the parent of their temporary folders, and the first to take the lock runs it."""
    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        shared = shared.parent
    out = shared / "tiny_run_alone"
    with open(shared / "tiny_run_alone.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (out / "eval.json").exists():
            run_tiny(str(out))
    return str(out)
