"""How saved runs fail on the validation layouts: still against an obstacle, or still moving.

    python -m benchmarks.failures RUN_DIR [RUN_DIR ...]

For each `jaxswarm.run --out` folder, every seed's reported greedy policy plays the 1000 layouts of
`evaluation.VALIDATION` (never a test set). Each failed episode is played again in full, and it
counts as "still" when the payload moved less than `STILL_METRES` over its last `STILL_TICKS`
ticks: a reactive policy pressed against an obstacle sees the same observation every tick and
stays there, while one still moving at the time limit is lost or slow. A still one is "frozen"
when its payload did not move at all on nearly every one of those ticks (`FROZEN_SHARE`): the
planar step refused every commanded motion as one its contacts could not settle. Writes
RUN_DIR/failures.json and RUN_DIR/failures.png (the first failures of the first seed that
fails), and prints one line per seed.
"""

import argparse
import os
import sys

import jax
import numpy as np

from benchmarks.common import first_folder_without
from jaxswarm import evaluation
from jaxswarm.analysis import load_run
from jaxswarm.files import write_json_atomically
from jaxswarm.plots import save_trajectories

STILL_TICKS = 1000
STILL_METRES = 0.2
# A still failure is "frozen" when the payload did not move at all on this share of those ticks:
# the planar step rejects a motion its contacts cannot settle and keeps the aggregate where it
# was (dynamics.resolve_contacts' residual), so a policy that keeps pushing into a pocket never
# slides along it.
FROZEN_SHARE = 0.9
DRAWN = 8


def frozen_share(path, window: int) -> np.ndarray:
    """(E, T, 2) payload paths -> (E,) share of the last `window` ticks on which the payload did
    not move at all."""
    path = np.asarray(path)[:, -window - 1 :]
    step = np.linalg.norm(np.diff(path, axis=1), axis=-1)
    return np.mean(step == 0.0, axis=1)


def failures(folder: str) -> dict:
    trainer, stacked, seeds = load_run(folder)
    keys = evaluation.layout_keys(evaluation.VALIDATION)
    params = trainer.env.check_params(trainer.config.env)
    score = jax.jit(lambda c: trainer.score(trainer.acting(c), keys).success)
    record = {"layouts": evaluation.VALIDATION.name, "episodes": int(keys.shape[0])}
    record.update(still_ticks=STILL_TICKS, still_metres=STILL_METRES, frozen_share=FROZEN_SHARE)
    record["per_seed"] = {}
    picture, pictured = os.path.join(folder, "failures.png"), False
    for i, seed in enumerate(seeds):
        carry = jax.tree.map(lambda x, i=i: x[i], stacked)
        failed = np.flatnonzero(~np.asarray(score(carry)))
        if not failed.size:
            record["per_seed"][str(seed)] = dict(
                failures=0, still=0, frozen=0, median_goal_distance_m=None
            )
            continue
        policy = trainer.policy(trainer.acting(carry))
        played = jax.jit(lambda k, p=policy: evaluation.evaluate(trainer.env, params, p, k))
        result = jax.device_get(played(keys[failed]))
        path = np.asarray(result.payload_path)  # (failures, max_steps, 2)
        window = min(STILL_TICKS, path.shape[1])  # a run's time limit may be shorter
        moved = np.linalg.norm(path[:, -1] - path[:, -window], axis=-1)
        to_goal = np.linalg.norm(path[:, -1] - np.asarray(params.goal), axis=-1)
        still = moved < STILL_METRES
        frozen = still & (frozen_share(path, window) >= FROZEN_SHARE)
        record["per_seed"][str(seed)] = {
            "failures": int(failed.size),
            "still": int(np.sum(still)),
            "frozen": int(np.sum(frozen)),
            "median_goal_distance_m": float(np.median(to_goal)),
        }
        if not pictured:  # the picture shows the first seed that fails
            pictured = True
            drawn = jax.tree.map(lambda x: x[:DRAWN], result)
            save_trajectories(
                picture,
                drawn,
                drawn.layout,
                params,
                num=DRAWN,
                names=[f"validation layout {j}" for j in failed[:DRAWN]],
                title=f"{os.path.basename(os.path.normpath(folder))}, seed {seed}: "
                "failed validation layouts",
            )
    write_json_atomically(os.path.join(folder, "failures.json"), record)
    return record


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="jaxswarm.run output folders")
    args = parser.parse_args(argv)
    if first_folder_without(args.runs) is not None:
        return 2
    for folder in args.runs:
        record = failures(folder)
        for seed, row in record["per_seed"].items():
            line = f"{folder} seed {seed}: {row['failures']} failures of {record['episodes']}"
            if row["failures"]:
                line += f", {row['still']} still ({row['frozen']} of them frozen), median "
                line += f"{row['median_goal_distance_m']:.1f} m"
                line += " from the goal"
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
