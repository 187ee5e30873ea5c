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


def test_a_child_records_the_tiny_runs_compiles_and_a_chunk(capsys):
    # The child's side, in this process (the session's own flags, at -O0): what each level's
    # fresh process prints for the parent to emit.
    compile_time.main(["--child", "tiny", "--repeats", "1"])
    record = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert sorted(record["compile_s"]) == ["chunk", "init", "score"]
    assert all(seconds > 0 for seconds in record["compile_s"].values())
    assert record["compile_total_s"] == sum(record["compile_s"].values())
    assert record["chunk_ticks"] == 20 and record["chunk_s"] > 0
    assert math.isfinite(record["loss_after_two_chunks"]) and record["loss_after_two_chunks"] > 0
