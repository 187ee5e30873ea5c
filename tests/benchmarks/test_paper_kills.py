"""A grid cell of `benchmarks.paper` killed at random moments and run again finishes with the
cell file an uninterrupted run writes (everything but the wall-clock fields)."""

import json
import os
import random
import signal
import subprocess
import sys

import pytest

CELL = "table1-dqn-ic-2-n4"
CELL_ARGS = [CELL, "--ticks", "600", "--seeds", "1"]
WALL_CLOCK = {"train_wall_s", "time"}


def _grid(root, timeout=None):
    proc = subprocess.Popen(
        [sys.executable, "-m", "benchmarks.paper", *CELL_ARGS, "--root", root],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGKILL)
        proc.communicate()
        return None
    assert proc.returncode == 0, err.decode()[-2000:]
    return proc.returncode


def _cell(root):
    with open(os.path.join(root, CELL + ".json")) as f:
        record = json.load(f)
    for point in record["curve"]:
        point.pop("wall_s")
    record["command"] = record["command"].replace(root, "ROOT")
    return {k: v for k, v in record.items() if k not in WALL_CLOCK}


@pytest.mark.slow
def test_a_killed_grid_cell_finishes_as_if_never_killed(tmp_path):
    reference = str(tmp_path / "reference")
    assert _grid(reference) == 0
    killed = str(tmp_path / "killed")
    moments = random.Random(7)
    kills = 0
    for _ in range(6):
        if _grid(killed, timeout=moments.uniform(3.0, 40.0)) == 0:
            break
        kills += 1
    else:
        assert _grid(killed) == 0
    assert kills >= 2, "no kill landed: widen the moments"
    assert _cell(killed) == _cell(reference)
