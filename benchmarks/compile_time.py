"""Compile time against run time, at XLA's default backend optimisation and at -O0.

    python -m benchmarks.compile_time [--levels default 0] [--runs tiny default] [--out FILE]

The default test tier compiles with `--xla_backend_optimization_level=0` (tests/conftest.py),
because its programs are small and run for a few ticks: compiling is most of its time. This
measures what that buys and what it costs. For each run (`tiny`: the device tests' tiny run,
tests/jaxswarm/tiny_runs.py; `default`: `python -m jaxswarm.run` with no arguments) and each
level, in a fresh process (XLA reads its flags once), it records the seconds to trace, lower and
compile the run's three main programs (init, one training chunk, the evaluation's score on the
test layouts) and the steady-state seconds of a chunk (best of `--repeats`).
`loss_after_two_chunks` is the second chunk's summed TD loss, so the records show whether the two
levels compute the same numbers.
"""

import argparse
import json
import os
import subprocess
import sys
import time

from benchmarks.common import emit

RUNS = {
    "tiny": [
        "--algo", "dqn", "--method", "gsp", "--steps", "40", "--envs", "4",
        "--set", "env.max_steps=60", "--set", "learning_starts=5", "--set", "dqn.batch_size=16",
        "--set", "dqn.hidden=[16, 16]", "--set", "chunk_ticks=20", "--eval-episodes", "4",
    ],
    "default": [],
}  # fmt: skip
LEVEL_FLAG = "--xla_backend_optimization_level"


def xla_flags(level: str, inherited: str = "") -> str:
    """XLA_FLAGS for a child at `level` ("default": XLA's own): the inherited flags, less any
    level they set (the test tier sets one)."""
    kept = [flag for flag in inherited.split() if not flag.startswith(LEVEL_FLAG)]
    if level != "default":
        kept.append(f"{LEVEL_FLAG}={level}")
    return " ".join(kept)


def measure(run: str, repeats: int) -> dict:
    """In this process, with whatever XLA_FLAGS it was started with: compile and chunk seconds."""
    import jax
    import numpy as np

    from benchmarks.common import environment_record
    from jaxswarm import evaluation
    from jaxswarm.run import build_parser, make_config
    from jaxswarm.train import make_train

    args = build_parser().parse_args(RUNS[run])
    config = make_config(args)
    trainer = make_train(config)
    chunk_ticks = min(config.chunk_ticks, config.total_ticks)
    key = jax.random.key(0)
    keys = evaluation.test_keys(args.eval_episodes)

    def compile_seconds(fn, *example):
        start = time.perf_counter()
        compiled = jax.jit(fn).lower(*example).compile()
        return compiled, time.perf_counter() - start

    init, init_s = compile_seconds(trainer.init, key)
    carry = init(key)
    chunk, chunk_compile_s = compile_seconds(lambda c: trainer.run_chunk(c, chunk_ticks), carry)
    acting = trainer.acting(carry)
    _, score_s = compile_seconds(lambda a: trainer.score(a, keys), acting)
    carry = chunk(chunk(carry))
    loss = float(np.asarray(jax.device_get(carry.stats.loss)).sum())
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        carry = jax.block_until_ready(chunk(carry))
        best = min(best, time.perf_counter() - start)
    return {
        "compile_s": {"init": init_s, "chunk": chunk_compile_s, "score": score_s},
        "compile_total_s": init_s + chunk_compile_s + score_s,
        "chunk_ticks": chunk_ticks,
        "chunk_s": best,
        "loss_after_two_chunks": loss,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        **environment_record(),
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", nargs="+", default=["default", "0"])
    parser.add_argument("--runs", nargs="+", default=list(RUNS), choices=list(RUNS))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out")
    parser.add_argument("--child", help=argparse.SUPPRESS)  # run name, measured in this process
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(measure(args.child, args.repeats)))
        return
    for run in args.runs:
        for level in args.levels:
            flags = xla_flags(level, os.environ.get("XLA_FLAGS", ""))
            child = [sys.executable, "-m", "benchmarks.compile_time", "--child", run,
                     "--repeats", str(args.repeats)]  # fmt: skip
            # No persistent compilation cache: every compile here is a real one.
            env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
            env.update(XLA_FLAGS=flags, JAX_ENABLE_COMPILATION_CACHE="false")
            done = subprocess.run(child, env=env, capture_output=True, text=True, check=True)
            record = json.loads(done.stdout.strip().splitlines()[-1])
            emit({"benchmark": "compile_time", "run": run, "level": level, **record}, args.out)


if __name__ == "__main__":
    main()
