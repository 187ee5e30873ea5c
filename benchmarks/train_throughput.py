"""Training throughput: robot transitions and gradient updates per second, compile time apart.

    python -m benchmarks.train_throughput [--algos dqn ddqn ddpg td3] [--methods ic gsp]
                                          [--seeds 1 8] [--ticks 500] [--out FILE]

For each algorithm and method, the whole training loop (environment, acting, replay, updates,
GSP) runs `--ticks` ticks with the paper's learner sizes (DQN 64-128, DDPG/TD3 400-300, batch 100,
one update per tick, one environment of 4 robots per seed) and reports steady-state rates at each
number of vmapped seeds. `update_gflops` is XLA's own count of one learning iteration's floating
point operations; `achieved_gflop_per_s` is that times the update rate.

The peak it is set against is measured first, on this machine: `peak_gflop_per_s` is the best
fp32 rate of XLA's matrix product over chains of products at the update's own shapes (batch x
hidden x hidden) and one large square product; `fraction_of_peak` = achieved / peak. Beside the
loop's rate, `update_only_per_s` times the learning iteration alone (a scan of updates on one
sampled batch each), so `loop_over_update_only` says what the environment, acting and replay
cost on top of the updates. SPEC section 8's estimate of the two cores' peak (330 GFLOP/s) stays
in `spec_peak_gflop_per_s` for comparison.
"""

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.common import emit, environment_record
from jaxswarm.config import paper_config
from jaxswarm.learners import replay_sample
from jaxswarm.train import make_train

SPEC_PEAK_GFLOPS = 330.0  # SPEC section 8's estimate for the two cores, not a measurement
PEAK_CHAIN = 32  # products per timed chain
LARGE_SQUARE = 1024


def _best_seconds(fn, *args, repeats=5):
    jax.block_until_ready(fn(*args))  # compile
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - start)
    return best


def product_chain(rows, width, chain):
    """-> (run, x, w): run(x, w) multiplies x (rows, width) by w (width, width) `chain` times.

    w is scaled so that the values stay of order one: a chain that overflowed would time inf
    and nan arithmetic rather than the products.
    """
    key_x, key_w = jax.random.split(jax.random.key(0))
    x = jax.random.normal(key_x, (rows, width), jnp.float32)
    w = jax.random.normal(key_w, (width, width), jnp.float32) / np.sqrt(width)
    run = jax.jit(lambda x, w: jax.lax.fori_loop(0, chain, lambda _, y: y @ w, x))
    return run, x, w


def matmul_gflops(rows, width, chain=PEAK_CHAIN):
    """fp32 GFLOP/s of XLA's (rows, width) @ (width, width) product, timed over a chain."""
    run, x, w = product_chain(rows, width, chain)
    return 2.0 * rows * width * width * chain / _best_seconds(run, x, w) / 1e9


def measured_peak(shapes):
    """{"peak_gflop_per_s": best rate, "peak_shapes": rate per "rows x width"} over the update's
    (rows, width) product shapes and one large square product."""
    rates = {
        f"{rows}x{width}": matmul_gflops(rows, width)
        for rows, width in sorted(set(shapes) | {(LARGE_SQUARE, LARGE_SQUARE)})
    }
    return {"peak_gflop_per_s": max(rates.values()), "peak_shapes": rates}


def update_only_rate(trainer, carry, num_updates=200):
    """Learning iterations per second alone (single seed): a scan of sample-and-update."""
    from jaxswarm import methods
    from jaxswarm.train import make_learner

    config = trainer.config
    learner = make_learner(config, methods.input_dim(config.method, config.num_robots))
    single = jax.tree.map(lambda x: x[0], carry)

    def updates(key, learner_state, replay):
        def one(state, key):
            batch = replay_sample(key, replay, config.learner.batch_size)
            return learner.update(key, state, batch)[0], None

        return jax.lax.scan(one, learner_state, jax.random.split(key, num_updates))[0]

    seconds = _best_seconds(jax.jit(updates), jax.random.key(1), single.learner, single.replay)
    return num_updates / seconds


def update_flops(trainer, carry):
    """XLA's flop count of one learning iteration on a sampled batch (single seed)."""
    from jaxswarm import methods
    from jaxswarm.train import make_learner

    config = trainer.config
    learner = make_learner(config, methods.input_dim(config.method, config.num_robots))

    def one(key, learner_state, replay):
        batch = replay_sample(key, replay, config.learner.batch_size)
        return learner.update(key, learner_state, batch)

    single = jax.tree.map(lambda x: x[0], carry)
    compiled = jax.jit(one).lower(jax.random.key(0), single.learner, single.replay).compile()
    analysis = compiled.cost_analysis()
    if isinstance(analysis, list):
        analysis = analysis[0]
    return float(analysis.get("flops", float("nan")))


def loop_config(algo, method, num_envs):
    """The paper's learner sizes, learning from the first tick, a buffer that fits in memory."""
    return paper_config(
        **{
            "algo": algo,
            "method": method,
            "num_envs": num_envs,
            "learning_starts": 0,
            f"{algo}.buffer_size": 100_000,
        }
    )


def make_timed_loop(config, num_seeds, num_ticks):
    """Compiles a chunk of num_ticks ticks for num_seeds vmapped seeds and runs it once.

    Returns (trainer, timed, first_s): timed() runs the next chunk and returns (carry, seconds);
    first_s is the first chunk's time, compilation included.
    """
    trainer = make_train(config)
    keys = jax.vmap(jax.random.key)(jnp.arange(num_seeds))
    carry = jax.jit(jax.vmap(trainer.init))(keys)
    chunk = jax.jit(jax.vmap(lambda c: trainer.run_chunk(c, num_ticks)))
    start = time.perf_counter()
    carry = jax.block_until_ready(chunk(carry))  # compiles, and fills the buffer past one batch
    first_s = time.perf_counter() - start

    def timed():
        nonlocal carry
        start = time.perf_counter()
        carry = jax.block_until_ready(chunk(carry))
        return carry, time.perf_counter() - start

    return trainer, timed, first_s


def measure(algo, method, num_seeds, num_ticks, num_envs, peak):
    config = loop_config(algo, method, num_envs)
    trainer, timed, first_s = make_timed_loop(config, num_seeds, num_ticks)
    carry, steady_s = timed()
    ticks_per_s = num_ticks / steady_s
    flops = update_flops(trainer, carry)
    updates_per_s = ticks_per_s * config.updates_per_tick * num_seeds
    only = update_only_rate(trainer, carry) if num_seeds == 1 else None
    timing = {} if only is None else {
        "update_only_per_s": only, "loop_over_update_only": updates_per_s / only
    }  # fmt: skip
    return {
        "benchmark": "train_throughput",
        "algo": algo,
        "method": method,
        "seeds": num_seeds,
        "num_envs": num_envs,
        "num_robots": config.num_robots,
        "batch_size": config.learner.batch_size,
        "hidden": list(config.learner.hidden),
        "ticks": num_ticks,
        "ticks_per_s": ticks_per_s,
        "robot_transitions_per_s": ticks_per_s * num_envs * config.num_robots * num_seeds,
        "updates_per_s": updates_per_s,
        "update_gflops": flops / 1e9,
        "achieved_gflop_per_s": flops / 1e9 * updates_per_s,
        **peak,
        "fraction_of_peak": flops / 1e9 * updates_per_s / peak["peak_gflop_per_s"],
        "spec_peak_gflop_per_s": SPEC_PEAK_GFLOPS,
        "compile_s": first_s - steady_s,
        "steady_s": steady_s,
        **timing,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", default=["dqn", "ddqn", "ddpg", "td3"])
    parser.add_argument("--methods", nargs="+", default=["ic", "gsp"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 8])
    parser.add_argument("--ticks", type=int, default=500)
    parser.add_argument("--envs", type=int, default=1)
    parser.add_argument("--out", default=None, help="append JSON lines to this file")
    args = parser.parse_args(argv)
    base = environment_record()
    shapes = []
    for algo in args.algos:
        learner = getattr(paper_config(algo=algo), algo)
        shapes += [(learner.batch_size, width) for width in learner.hidden]
    peak = measured_peak(shapes)
    for algo in args.algos:
        for method in args.methods:
            for num_seeds in args.seeds:
                record = measure(algo, method, num_seeds, args.ticks, args.envs, peak)
                emit({**record, **base}, args.out)


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
