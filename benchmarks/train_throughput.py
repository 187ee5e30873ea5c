"""Training throughput: robot transitions and gradient updates per second, compile time apart.

    python -m benchmarks.train_throughput [--algos dqn ddqn ddpg td3] [--methods ic gsp]
                                          [--seeds 1 8] [--ticks 500] [--out FILE]

For each algorithm and method, the whole training loop (environment, acting, replay, updates,
GSP) runs `--ticks` ticks with the paper's learner sizes (DQN 64-128, DDPG/TD3 400-300, batch 100,
one update per tick, one environment of 4 robots per seed) and reports steady-state rates at each
number of seeds. One seed runs the program the CLI runs (`jaxswarm.run` trains seeds one after
another, never vmapped); more seeds are vmapped into one program. Either way the carry is donated,
as the CLI donates it, so that a chunk updates the replay buffer in place instead of copying it.

`update_gflops` is XLA's own count of one learning iteration's floating point operations, averaged
over a policy-delay cycle: TD3's actor and targets move on every second iteration, and XLA counts
both branches of a `cond`, so each iteration of the cycle is counted with its step fixed, which
folds the branch away. `achieved_gflop_per_s` is that times the update rate. Under `vmap` the
`cond` becomes a select that computes the actor step on every iteration and discards half of
them, so vmapped TD3 seeds do more arithmetic than they count.

The peak it is set against is measured first, on this machine: `peak_gflop_per_s` is the best
fp32 rate of XLA's matrix product over chains of products at the update's own shapes (batch x
hidden x hidden) and one large square product; `fraction_of_peak` = achieved / peak. Beside the
loop's rate, `update_only_per_s` times the learning iteration alone (a scan of updates on one
sampled batch each), so `loop_over_update_only` says what the environment, acting and replay
cost on top of the updates. The two cores switch between two speeds from minute to minute
(benchmarks/README.md), so the loop and the update-only scan are timed in alternation, `ROUNDS`
times, and the ratio is the median of each round's own ratio
(`loop_over_update_only_rounds`): timed minutes apart, the two could land on different speeds.
SPEC section 8's estimate of the two cores' peak (330 GFLOP/s) stays in `spec_peak_gflop_per_s`
for comparison.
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
STEADY_CHUNKS = 3  # timed chunks after the compiling one; the loop's rate is the best of them
ROUNDS = 3  # one seed: rounds of loop chunks, each followed by an update-only scan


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


def make_update_only(trainer, num_updates=200):
    """-> rate(carry): learning iterations per second alone (single seed), the best of a few
    scans of sample-and-update on the carry's learner and replay. Compiled once, so that it can
    be timed again between loop chunks."""
    from jaxswarm import methods
    from jaxswarm.train import make_learner

    config = trainer.config
    learner = make_learner(config, methods.input_dim(config.method, config.num_robots))

    def updates(key, learner_state, replay):
        def one(state, key):
            batch = replay_sample(key, replay, config.learner.batch_size)
            return learner.update(key, state, batch)[0], None

        return jax.lax.scan(one, learner_state, jax.random.split(key, num_updates))[0]

    run = jax.jit(updates)

    def rate(single):
        return num_updates / _best_seconds(run, jax.random.key(1), single.learner, single.replay)

    return rate


def iteration_flops(trainer, carry, step):
    """XLA's flop count of the learning iteration that follows `step` (single seed). The step is
    a constant of the program, so XLA folds the policy-delay `cond` to the branch that runs."""
    from jaxswarm import methods
    from jaxswarm.train import make_learner

    config = trainer.config
    learner = make_learner(config, methods.input_dim(config.method, config.num_robots))
    learner_state = carry.learner.replace(step=jnp.asarray(step, jnp.int32))

    def one(key, replay):
        batch = replay_sample(key, replay, config.learner.batch_size)
        return learner.update(key, learner_state, batch)

    analysis = jax.jit(one).lower(jax.random.key(0), carry.replay).compile().cost_analysis()
    if isinstance(analysis, list):
        analysis = analysis[0]
    return float(analysis.get("flops", float("nan")))


def update_flops(trainer, carry):
    """The mean flop count of one learning iteration over a policy-delay cycle (single seed):
    TD3 steps its actor on one iteration in two, DDPG and DQN on every one."""
    delay = getattr(trainer.config.learner, "policy_delay", 1)
    return float(np.mean([iteration_flops(trainer, carry, step) for step in range(delay)]))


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
    """Compiles a chunk of num_ticks ticks, for one seed as the CLI runs it or for num_seeds
    vmapped seeds, with the carry donated as in the CLI, and runs it once.

    Returns (trainer, timed, first_s): timed() runs the next chunk and returns (carry, seconds);
    first_s is the first chunk's time, compilation included.
    """
    trainer = make_train(config)

    def run_chunk(carry):
        return trainer.run_chunk(carry, num_ticks)

    if num_seeds == 1:
        carry = jax.jit(trainer.init)(jax.random.key(0))
    else:
        carry = jax.jit(jax.vmap(trainer.init))(jax.vmap(jax.random.key)(jnp.arange(num_seeds)))
        run_chunk = jax.vmap(run_chunk)
    chunk = jax.jit(run_chunk, donate_argnums=0)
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
    update_only = make_update_only(trainer) if num_seeds == 1 else None
    # Each round: the best of a few chunks, as the update-only rate is the best of a few scans,
    # then (one seed) the update-only scan right after it, on the same speed of the cores.
    loop_s, only_rates = [], []
    for _ in range(ROUNDS if update_only else 1):
        best = float("inf")
        for _ in range(STEADY_CHUNKS):
            carry, seconds = timed()
            best = min(best, seconds)
        loop_s.append(best)
        if update_only:
            only_rates.append(update_only(carry))
    steady_s = min(loop_s)
    ticks_per_s = num_ticks / steady_s
    single = carry if num_seeds == 1 else jax.tree.map(lambda x: x[0], carry)
    flops = update_flops(trainer, single)
    updates_per_s = ticks_per_s * config.updates_per_tick * num_seeds
    timing = {}
    if update_only:
        ratios = [
            num_ticks / s * config.updates_per_tick / only
            for s, only in zip(loop_s, only_rates, strict=True)
        ]
        timing = {
            "update_only_per_s": max(only_rates),
            "loop_over_update_only": float(np.median(ratios)),
            "loop_over_update_only_rounds": ratios,
        }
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
