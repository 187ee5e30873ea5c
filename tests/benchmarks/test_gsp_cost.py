"""benchmarks.gsp_cost: the programs it times (the timing itself is a benchmark, not a test)."""

import dataclasses

import pytest

from benchmarks import gsp_cost


def test_it_times_ic_and_gsp_at_each_batch_with_nothing_else_changed():
    configs = gsp_cost.programs("ddqn", "2", [256, 100])
    assert list(configs) == ["ic", "gsp-batch-256", "gsp-batch-100"]
    assert [configs[n].gsp.batch_size for n in ("gsp-batch-256", "gsp-batch-100")] == [256, 100]
    # The GSP programs differ from each other in the batch alone, and from IC in the method.
    low = configs["gsp-batch-100"]
    assert dataclasses.replace(low, gsp=configs["gsp-batch-256"].gsp) == configs["gsp-batch-256"]
    assert dataclasses.replace(low, method="ic", gsp=configs["ic"].gsp) == configs["ic"]


def test_bad_sizes_are_a_usage_error():
    with pytest.raises(SystemExit) as raised:
        gsp_cost.main(["--ticks", "0"])
    assert raised.value.code == 2
