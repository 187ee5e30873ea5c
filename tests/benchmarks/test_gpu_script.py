"""benchmarks/gpu.sh, at its small sizes on the CPU: every part runs and writes its JSON."""

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_the_gpu_script_writes_every_json_at_small_sizes(tmp_path):
    env = dict(os.environ, SIZES="small", OUT=str(tmp_path))
    subprocess.run(["bash", str(REPO / "benchmarks" / "gpu.sh")], env=env, check=True)
    env_rows = [json.loads(line) for line in open(tmp_path / "env_throughput.jsonl")]
    assert [r["batch"] for r in env_rows] == [1, 64]
    assert all(r["env_steps_per_s"] > 0 for r in env_rows)
    mjx_rows = [json.loads(line) for line in open(tmp_path / "env_throughput_mjx.jsonl")]
    assert [(r["batch"], r["physics"]) for r in mjx_rows] == [(4, "mjx")]
    assert mjx_rows[0]["env_steps_per_s"] > 0
    train_rows = [json.loads(line) for line in open(tmp_path / "train_throughput.jsonl")]
    assert {(r["method"], r["seeds"]) for r in train_rows} == {
        ("ic", 1),
        ("ic", 2),
        ("gsp", 1),
        ("gsp", 2),
    }
    for row in train_rows:
        assert row["peak_gflop_per_s"] == max(row["peak_shapes"].values()) > 0
        assert (
            abs(row["fraction_of_peak"] * row["peak_gflop_per_s"] - row["achieved_gflop_per_s"])
            < 1e-6
        )
    assert all(r["update_only_per_s"] > 0 for r in train_rows if r["seeds"] == 1)
    timed = json.load(open(tmp_path / "default_run_time.json"))
    assert timed["wall_s"] > 0 and timed["ticks"] == 100 and "device" in timed
