"""What the GSP network's update costs a training chunk, at each GSP batch size, IC beside it.

    python -m benchmarks.gsp_cost [--batches 256 100] [--algo ddqn] [--obstacles 2]
                                  [--ticks 2000] [--rounds 5] [--out FILE]

Trains the strong preset's program (one seed, 32 environments, as `jaxswarm.run` runs it) with
IC and with GSP at each `--batches` size, and times chunks of `--ticks` ticks. The two cores
change speed from minute to minute (benchmarks/README.md), so the programs are compiled first
and then timed in alternation, one chunk each per round; `chunk_s_rounds` lists every round and
`over_ic_rounds` each round's ratio to IC's chunk of the same round, whose median is
`over_ic`. Compile time (the first chunk, which also fills the replay past its first batch) is
apart in `first_chunk_s`. Prints one JSON line per program and appends it to `--out`.
"""

import argparse
import statistics

from benchmarks.common import emit, environment_record
from benchmarks.train_throughput import make_timed_loop
from jaxswarm.config import strong_config


def programs(algo, obstacles, batches):
    """{name: config}: IC first, then GSP at each batch size."""
    base = dict(algo=algo, obstacles=obstacles)
    configs = {"ic": strong_config(method="ic", **base)}
    for batch in batches:
        configs[f"gsp-batch-{batch}"] = strong_config(
            method="gsp", **base, **{"gsp.batch_size": batch}
        )
    return configs


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, nargs="+", default=[256, 100])
    parser.add_argument("--algo", default="ddqn", choices=("dqn", "ddqn", "ddpg", "td3"))
    parser.add_argument("--obstacles", default="2", choices=("0", "2", "4", "gate"))
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    if min(args.batches) < 1 or args.ticks < 1 or args.rounds < 1:
        parser.error("--batches, --ticks and --rounds take positive integers")
    timers, first = {}, {}
    for name, config in programs(args.algo, args.obstacles, args.batches).items():
        _, timers[name], first[name] = make_timed_loop(config, 1, args.ticks)
    rounds = {name: [] for name in timers}
    for _ in range(args.rounds):
        for name, timed in timers.items():
            rounds[name].append(timed()[1])
    environment = environment_record()
    for name, seconds in rounds.items():
        ratios = [s / ic for s, ic in zip(seconds, rounds["ic"], strict=True)]
        emit(
            {
                "benchmark": "gsp_cost",
                "program": name,
                "algo": args.algo,
                "obstacles": args.obstacles,
                "ticks": args.ticks,
                "first_chunk_s": first[name],
                "chunk_s": statistics.median(seconds),
                "chunk_s_rounds": seconds,
                "over_ic": statistics.median(ratios),
                "over_ic_rounds": ratios,
                **environment,
            },
            args.out,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
