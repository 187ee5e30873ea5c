"""The training-throughput benchmark's own peak: measured at the update's shapes, never assumed."""

import numpy as np

from benchmarks import train_throughput


def test_the_peak_is_the_best_rate_over_the_updates_shapes_and_a_large_square(monkeypatch):
    monkeypatch.setattr(train_throughput, "LARGE_SQUARE", 64)
    peak = train_throughput.measured_peak([(8, 16), (8, 32), (8, 16)])
    assert sorted(peak["peak_shapes"]) == ["64x64", "8x16", "8x32"]
    assert peak["peak_gflop_per_s"] == max(peak["peak_shapes"].values())
    assert all(np.isfinite(rate) and rate > 0 for rate in peak["peak_shapes"].values())


def test_a_chain_of_products_keeps_its_values_of_order_one():
    # A chain that overflowed would time inf and nan arithmetic, not the products.
    run, x, w = train_throughput.product_chain(16, 1024, train_throughput.PEAK_CHAIN)
    scale = float(np.sqrt(np.mean(np.square(run(x, w)))))
    assert 1e-3 < scale < 1e3, scale


def test_versus_sb3_alternates_the_two_learners_and_compares_medians(monkeypatch):
    """SB3 itself is an optional extra; a stand-in that records when it runs takes its place."""
    from benchmarks import versus_sb3

    calls = []
    real_loop = versus_sb3.make_timed_loop

    def recording_loop(config, num_seeds, num_ticks):
        trainer, timed, first_s = real_loop(config, num_seeds, num_ticks)

        def timed_and_recorded():
            calls.append("jaxswarm")
            return timed()

        return trainer, timed_and_recorded, first_s

    def stand_in(algo, num_envs):
        def timed(num_ticks):
            calls.append("sb3")
            return 10.0 * len(calls)  # ticks (= updates) per second, a different one each round

        return timed

    monkeypatch.setattr(versus_sb3, "make_timed_loop", recording_loop)
    monkeypatch.setattr(versus_sb3, "make_timed_learner", stand_in)
    record = versus_sb3.compare("dqn", num_ticks=8, num_rounds=3)
    assert calls == ["jaxswarm", "sb3"] * 3
    assert record["sb3_updates_per_s"] == [20.0, 40.0, 60.0]
    assert len(record["jaxswarm_updates_per_s"]) == 3
    assert record["speedup"] == np.median(record["jaxswarm_updates_per_s"]) / 40.0
