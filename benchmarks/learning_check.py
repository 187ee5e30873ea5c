"""Time to learn: each algorithm with IC and GSP on 2 cylinders, fast preset beside the paper's.

    python -m benchmarks.learning_check [--algos td3 ddpg ddqn dqn] [--methods ic gsp]
                                        [--presets fast paper] [--ticks 60000] [--seeds 1]

Each cell is one `python -m jaxswarm.run` into benchmarks/results/learning_check/<cell>/ with a
greedy evaluation on the 100 test layouts every `--eval-every` chunks, so metrics.jsonl holds
success against wall-clock time. A finished cell (its eval.json exists) is skipped, so the check
can be stopped and restarted; a summary line per cell goes to
benchmarks/results/learning_check.jsonl.
"""

import argparse
import json
import os

from benchmarks.common import emit, environment_record
from jaxswarm.run import main as run_main

RESULTS = os.path.join("benchmarks", "results", "learning_check")


def cell_name(preset, algo, method, obstacles):
    return f"{preset}-{algo}-{method}-{obstacles}"


def run_cell(preset, algo, method, obstacles, ticks, seeds, eval_every, root=RESULTS):
    out = os.path.join(root, cell_name(preset, algo, method, obstacles))
    if os.path.isfile(os.path.join(out, "eval.json")):
        return out, False
    argv = [
        "--preset",
        preset,
        "--algo",
        algo,
        "--method",
        method,
        "--obstacles",
        obstacles,
        "--steps",
        str(ticks),
        "--seeds",
        str(seeds),
        "--out",
        out,
        "--no-progress",
        "--set",
        f"eval_every={eval_every}",
    ]
    if preset == "paper":
        # One environment per seed as the paper, but enough of them to see anything in the budget.
        argv += ["--envs", "32"]
    if os.path.isfile(os.path.join(out, "config.json")):
        argv = ["--out", out, "--resume", "--no-progress"]
    code = run_main(argv)
    if code != 0:
        raise SystemExit(f"cell {out} failed with exit code {code}")
    return out, True


def summarize(out):
    report = json.load(open(os.path.join(out, "eval.json")))
    rows = [json.loads(line) for line in open(os.path.join(out, "metrics.jsonl"))]
    curve = [(r["wall_s"], r["eval_success"]) for r in rows if "eval_success" in r]
    return {
        "cell": os.path.basename(out),
        "success_rate": report["success_rate"],
        "ci95": report["ci95"],
        "scripted_success_rate": report["scripted_success_rate"],
        "train_wall_s": report["train_wall_s"],
        "ticks": report["ticks"],
        "success_vs_wall_s": curve,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", default=["td3", "ddpg", "ddqn", "dqn"])
    parser.add_argument("--methods", nargs="+", default=["ic", "gsp"])
    parser.add_argument("--presets", nargs="+", default=["fast", "paper"])
    parser.add_argument("--obstacles", default="2")
    parser.add_argument("--ticks", type=int, default=60_000)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--eval-every", type=int, default=5)
    parser.add_argument("--root", default=RESULTS)
    args = parser.parse_args(argv)
    base = environment_record()
    for preset in args.presets:
        for algo in args.algos:
            for method in args.methods:
                out, ran = run_cell(
                    preset,
                    algo,
                    method,
                    args.obstacles,
                    args.ticks,
                    args.seeds,
                    args.eval_every,
                    args.root,
                )
                if ran:
                    emit(
                        {**summarize(out), **base},
                        os.path.join(os.path.dirname(args.root), "learning_check.jsonl"),
                    )


if __name__ == "__main__":
    main()
