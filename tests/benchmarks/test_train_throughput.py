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
