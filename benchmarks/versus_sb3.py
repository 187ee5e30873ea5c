"""jaxswarm against stable-baselines3 in one process, measured in alternating rounds.

    python -m benchmarks.versus_sb3 [--algos td3 dqn] [--ticks 300] [--rounds 3] [--out FILE]

Both learn the same task with the paper's sizes (TD3 400-300, DQN 64-128, batch 100, one update
per tick, one environment of 4 robots, IC). Each learner is built and warmed once; then the
rounds alternate: a jaxswarm chunk of `--ticks` ticks, an SB3 `learn` of as many ticks, and so
on, so that a change in the machine's load falls on both. One JSON line per algorithm with every
round's rates, their medians and `speedup` = median jaxswarm / median SB3 updates per second.
Needs the `[compare]` extra (torch, stable-baselines3).
"""

import argparse
import os
import statistics

# torch's OpenMP threads spin for a while after each operation by default. In one process with
# XLA's thread pool, that spinning took the cores from the jaxswarm rounds (TD3 measured 1.8x
# SB3 with spinning, 3.0x without). Passive waiting lets each side have the two cores in turn.
# It must be set before torch is imported.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from benchmarks.common import emit, environment_record
from benchmarks.sb3_compare import make_timed_learner
from benchmarks.train_throughput import loop_config, make_timed_loop


def compare(algo, num_ticks, num_rounds):
    config = loop_config(algo, "ic", num_envs=1)
    _, timed_jax, _ = make_timed_loop(config, num_seeds=1, num_ticks=num_ticks)
    timed_sb3 = make_timed_learner(algo, num_envs=1)
    ours, theirs = [], []
    for _ in range(num_rounds):
        _, seconds = timed_jax()
        ours.append(num_ticks * config.updates_per_tick / seconds)
        theirs.append(timed_sb3(num_ticks))  # one gradient step per tick
    return {
        "benchmark": "versus_sb3",
        "algo": algo,
        "method": "ic",
        "ticks_per_round": num_ticks,
        "jaxswarm_updates_per_s": ours,
        "sb3_updates_per_s": theirs,
        "jaxswarm_median": statistics.median(ours),
        "sb3_median": statistics.median(theirs),
        "speedup": statistics.median(ours) / statistics.median(theirs),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", default=["td3", "dqn"], choices=["td3", "dqn"])
    parser.add_argument("--ticks", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", default=None, help="append JSON lines to this file")
    args = parser.parse_args(argv)
    base = environment_record()
    import torch

    for algo in args.algos:
        emit(
            {**compare(algo, args.ticks, args.rounds), **base, "torch": torch.__version__}, args.out
        )


if __name__ == "__main__":
    main()
