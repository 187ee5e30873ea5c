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


def _small_config(algo):
    from jaxswarm.config import paper_config

    return paper_config(
        **{
            "algo": algo,
            "num_envs": 1,
            "learning_starts": 0,
            f"{algo}.hidden": (8, 8),
            f"{algo}.batch_size": 4,
            f"{algo}.buffer_size": 64,
        }
    )


def test_td3_flops_are_the_mean_over_its_policy_delay_cycle():
    """XLA counts both branches of TD3's policy-delay cond; each iteration is counted with its
    branch folded away, so the critic-only iteration counts less than the one with the actor."""
    import jax

    from jaxswarm.train import make_train

    for algo, delay in (("td3", 2), ("ddpg", 1)):
        trainer = make_train(_small_config(algo))
        carry = jax.jit(trainer.init)(jax.random.key(0))
        counts = [train_throughput.iteration_flops(trainer, carry, step) for step in range(2)]
        mean = train_throughput.update_flops(trainer, carry)
        if delay == 2:
            critic_only, with_actor = counts  # step 0 -> iteration 1 skips the actor; 1 -> 2
            assert critic_only < with_actor
            assert mean == (critic_only + with_actor) / 2
        else:
            assert counts[0] == counts[1] == mean


def test_one_seed_runs_the_clis_single_seed_program_and_more_are_vmapped():
    config = _small_config("dqn")
    _, timed, _ = train_throughput.make_timed_loop(config, num_seeds=1, num_ticks=3)
    carry, _ = timed()  # runs again after the first chunk donated its carry
    assert carry.tick.shape == () and int(carry.tick) == 6
    _, timed, _ = train_throughput.make_timed_loop(config, num_seeds=2, num_ticks=3)
    carry, _ = timed()
    assert carry.tick.shape == (2,) and carry.tick.tolist() == [6, 6]


def test_the_loops_ratio_is_the_median_of_rounds_each_timed_beside_its_own_update_scan(
    monkeypatch,
):
    """The cores switch speeds between minutes: a fast loop chunk set against a slow
    update-only scan would overstate the ratio, so each round's loop is set against the scan
    timed right after it. Round 2 ran fast on both; its best figures alone would give 0.5."""
    chunk_s = iter([1.0, 1.2, 1.1, 0.5, 0.6, 0.7, 1.0, 1.3, 1.4])  # three chunks a round
    only_rates = iter([125.0, 400.0, 100.0])  # updates/s of the scan after each round

    def fake_loop(config, num_seeds, num_ticks):
        return "trainer", lambda: ("carry", next(chunk_s)), 2.0

    monkeypatch.setattr(train_throughput, "make_timed_loop", fake_loop)
    monkeypatch.setattr(
        train_throughput, "make_update_only", lambda trainer: lambda carry: next(only_rates)
    )
    monkeypatch.setattr(train_throughput, "update_flops", lambda trainer, carry: 1e9)
    peak = {"peak_gflop_per_s": 100.0, "peak_shapes": {}}
    record = train_throughput.measure("dqn", "ic", 1, 100, 1, peak)
    assert record["loop_over_update_only_rounds"] == [0.8, 0.5, 1.0]
    assert record["loop_over_update_only"] == 0.8
    assert record["updates_per_s"] == 200.0 and record["update_only_per_s"] == 400.0
