"""The compile-time benchmark: each level in its own process, with only its own level flag."""

import json
import math

from benchmarks import compile_time


def test_a_level_replaces_the_inherited_one_and_default_sets_none():
    inherited = "--xla_force_host_platform_device_count=2 --xla_backend_optimization_level=0"
    assert (
        compile_time.xla_flags("default", inherited) == "--xla_force_host_platform_device_count=2"
    )
    assert compile_time.xla_flags("2", inherited).split() == [
        "--xla_force_host_platform_device_count=2",
        "--xla_backend_optimization_level=2",
    ]


def test_the_tiny_run_at_level_0_records_its_compiles_and_a_chunk(tmp_path):
    out = tmp_path / "compile_time.jsonl"
    compile_time.main(["--runs", "tiny", "--levels", "0", "--repeats", "1", "--out", str(out)])
    (record,) = [json.loads(line) for line in out.read_text().splitlines()]
    assert record["run"] == "tiny" and record["level"] == "0"
    assert record["xla_flags"].split().count("--xla_backend_optimization_level=0") == 1
    assert sorted(record["compile_s"]) == ["chunk", "init", "score"]
    assert all(seconds > 0 for seconds in record["compile_s"].values())
    assert record["chunk_ticks"] == 20 and record["chunk_s"] > 0
    assert math.isfinite(record["loss_after_two_chunks"]) and record["loss_after_two_chunks"] > 0
