"""Training throughput: robot transitions and gradient updates per second, compile time apart.

    python -m benchmarks.train_throughput [--algos dqn ddqn ddpg td3] [--methods ic gsp]
                                          [--seeds 1 8] [--ticks 500] [--out FILE]

For each algorithm and method, the whole training loop (environment, acting, replay, updates,
GSP) runs `--ticks` ticks with the paper's learner sizes (DQN 64-128, DDPG/TD3 400-300, batch 100,
one update per tick, one environment of 4 robots per seed) and reports steady-state rates at each
number of vmapped seeds. `update_gflops` is XLA's own count of one learning iteration's floating
point operations; `achieved_gflop_per_s` is that times the update rate, to compare with the two
cores' fp32 peak (about 330 GFLOP/s on the CI machine, SPEC section 8).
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

CPU_PEAK_GFLOPS = 330.0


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


def measure(algo, method, num_seeds, num_ticks, num_envs):
    config = paper_config(
        **{
            "algo": algo,
            "method": method,
            "num_envs": num_envs,
            "learning_starts": 0,
            f"{algo}.buffer_size": 100_000,
        }
    )
    trainer = make_train(config)
    keys = jax.vmap(jax.random.key)(jnp.arange(num_seeds))
    carry = jax.jit(jax.vmap(trainer.init))(keys)
    chunk = jax.jit(jax.vmap(lambda c: trainer.run_chunk(c, num_ticks)))
    start = time.perf_counter()
    carry = jax.block_until_ready(chunk(carry))  # compiles, and fills the buffer past one batch
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    carry = jax.block_until_ready(chunk(carry))
    steady_s = time.perf_counter() - start
    ticks_per_s = num_ticks / steady_s
    flops = update_flops(trainer, carry)
    updates_per_s = ticks_per_s * config.updates_per_tick * num_seeds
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
        "cpu_peak_gflop_per_s": CPU_PEAK_GFLOPS,
        "compile_s": compile_s - steady_s,
        "steady_s": steady_s,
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
    for algo in args.algos:
        for method in args.methods:
            for num_seeds in args.seeds:
                record = measure(algo, method, num_seeds, args.ticks, args.envs)
                emit({**record, **base}, args.out)


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
