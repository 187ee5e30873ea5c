"""Seconds to score one saved policy: every episode for the whole time limit, or the queue.

    python -m benchmarks.eval_speed RUN_DIR [RUN_DIR ...] [--episodes 1000] [--out FILE]

For each `jaxswarm.run --out` folder, the first seed's reported policy plays the first
`--episodes` layouts of the 1000-layout test set twice: through `evaluation.evaluate` (each
episode steps for all 2500 ticks, frozen once it has ended, as the paths of a picture need) and
through `evaluation.outcomes` (a queue of episodes that refills a slot when its episode ends and
stops when the last one does). One JSON object per run: compile (first call) and steady (second
call) seconds of each, the mean episode length, and whether the two agree on every layout's
success and length. Scores are what runs report and what checkpoint selection spends its time
on, so they are worth timing on a quiet machine.
"""

import argparse
import time

import jax
import numpy as np

from benchmarks.common import emit, environment_record
from jaxswarm import evaluation
from jaxswarm.analysis import load_run


def _timed(fn, *args) -> tuple[object, float, float]:
    """-> (result, seconds of the first call, which compiles, seconds of the second)."""
    start = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - start
    start = time.perf_counter()
    result = jax.block_until_ready(fn(*args))
    return result, first, time.perf_counter() - start


def measure(folder: str, num_episodes: int) -> dict:
    trainer, stacked, _ = load_run(folder)
    carry = trainer.acting(jax.tree.map(lambda x: x[0], stacked))
    params = trainer.env.check_params(trainer.config.env)
    policy = trainer.policy(carry)
    keys = evaluation.layout_keys(evaluation.TEST_1000, num_episodes)
    full, full_first, full_steady = _timed(
        jax.jit(lambda k: evaluation.evaluate(trainer.env, params, policy, k)), keys
    )
    queued, queued_first, queued_steady = _timed(
        jax.jit(lambda k: evaluation.outcomes(trainer.env, params, policy, k)), keys
    )
    return {
        "run": folder,
        "algo": trainer.config.algo,
        "method": trainer.config.method,
        "episodes": num_episodes,
        "success_rate": float(np.mean(queued.success)),
        "mean_length": float(np.mean(queued.length)),
        "max_steps": int(params.max_steps),
        "evaluate_compile_s": full_first - full_steady,
        "evaluate_s": full_steady,
        "outcomes_compile_s": queued_first - queued_steady,
        "outcomes_s": queued_steady,
        "speedup": full_steady / queued_steady,
        "same_success": bool(np.array_equal(full.success, queued.success)),
        "same_length": bool(np.array_equal(full.length, queued.length)),
        "slots": evaluation.OUTCOME_SLOTS,
        **environment_record(),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="jaxswarm.run --out folders")
    parser.add_argument("--episodes", type=int, default=1000, help="layouts of the 1000-set")
    parser.add_argument("--out", help="also append the JSON lines to this file")
    args = parser.parse_args(argv)
    if not 1 <= args.episodes <= evaluation.TEST_1000.size:
        parser.error(f"--episodes {args.episodes} is out of range; allowed 1 to 1000")
    for folder in args.runs:
        emit(measure(folder, args.episodes), args.out)


if __name__ == "__main__":
    main()
