"""Scores saved runs on the validation layouts, the only layouts anything may be chosen on.

    python -m benchmarks.validate RUN_DIR [RUN_DIR ...]

For each `jaxswarm.run --out` folder, every seed's final greedy policy plays the 1000 layouts of
`evaluation.VALIDATION` (their own seed and stream, disjoint from both test sets). A run that
keeps a Polyak average of its params (`policy_ema_tau`) is scored twice, with the average and
with the last iterate, so one run compares the two. Writes RUN_DIR/validation.json and prints
one line per run. Scripted's score on the same layouts is in the file too.
"""

import argparse
import os
import sys

import jax
import numpy as np

from jaxswarm import evaluation
from jaxswarm.analysis import load_run
from jaxswarm.baseline import evaluate_scripted
from jaxswarm.files import write_json_atomically
from jaxswarm.train import evaluate_carry


def validate(folder: str) -> dict:
    trainer, stacked, seeds = load_run(folder)
    keys = evaluation.layout_keys(evaluation.VALIDATION)
    evaluate = jax.jit(lambda c: evaluate_carry(trainer, c, keys))
    carries = [jax.tree.map(lambda x, i=i: x[i], stacked) for i in range(len(seeds))]

    def rates(carries):
        return {
            str(s): float(np.mean(jax.device_get(evaluate(c).success)))
            for s, c in zip(seeds, carries, strict=True)
        }

    record = {"layouts": evaluation.VALIDATION.name, "episodes": int(keys.shape[0])}
    record["per_seed"] = rates(carries)
    record["success_rate"] = float(np.mean(list(record["per_seed"].values())))
    if carries[0].policy_ema is not None:
        last_iterate = [c.replace(policy_ema=None) for c in carries]
        record["per_seed_last_iterate"] = rates(last_iterate)
        record["success_rate_last_iterate"] = float(
            np.mean(list(record["per_seed_last_iterate"].values()))
        )
    record["scripted_success_rate"], _ = evaluate_scripted(
        trainer.env, trainer.config.env, keys=keys
    )
    write_json_atomically(os.path.join(folder, "validation.json"), record)
    return record


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="jaxswarm.run output folders")
    args = parser.parse_args(argv)
    for folder in args.runs:
        if not os.path.isfile(os.path.join(folder, "config.json")):
            print(
                f"error: {folder} is not a jaxswarm.run output folder (no config.json)",
                file=sys.stderr,
            )
            return 2
    for folder in args.runs:
        r = validate(folder)
        seeds = " / ".join(f"{100 * v:.1f}" for v in r["per_seed"].values())
        line = f"{folder}: validation {100 * r['success_rate']:.1f}% ({seeds})"
        if "per_seed_last_iterate" in r:
            last = " / ".join(f"{100 * v:.1f}" for v in r["per_seed_last_iterate"].values())
            line += f"; last iterate {100 * r['success_rate_last_iterate']:.1f}% ({last})"
        print(f"{line}; scripted {100 * r['scripted_success_rate']:.1f}%", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
