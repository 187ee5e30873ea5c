"""Scores saved runs on the validation layouts, the only layouts anything may be chosen on.

    python -m benchmarks.validate RUN_DIR [RUN_DIR ...] [--epsilons 0.01,0.05]

For each `jaxswarm.run --out` folder, every seed's final greedy policy plays the 1000 layouts of
`evaluation.VALIDATION` (their own seed and stream, disjoint from both test sets). A run that
keeps a Polyak average of its params (`policy_ema_tau`), or that chose its policy on the
selection layouts (`select_every`), is scored twice: with the policy it reports and with the last
iterate, so one run compares the two. Writes RUN_DIR/validation.json and prints
one line per run. Scripted's score on the same layouts is in the file too, and how the seeds'
failures overlap: the share of layouts that some seed solves and that every seed solves (when
seeds fail on different layouts, no layout is out of reach and the loss is the policies').
`--epsilons` also scores each DQN/DDQN seed acting epsilon-greedy at those epsilons (does a
little noise free a policy that gets stuck?).
"""

import argparse
import json
import os
import sys

import jax
import numpy as np

from jaxswarm import evaluation
from jaxswarm.analysis import load_run
from jaxswarm.baseline import evaluate_scripted
from jaxswarm.files import write_json_atomically


def validate(folder: str, epsilons=()) -> dict:
    trainer, stacked, seeds = load_run(folder)
    keys = evaluation.layout_keys(evaluation.VALIDATION)
    # One compiled evaluation for the reported policies and the last iterates (`acting`).
    score = jax.jit(lambda c: trainer.score(c, keys))
    carries = [jax.tree.map(lambda x, i=i: x[i], stacked) for i in range(len(seeds))]

    def successes(carries):
        return [np.asarray(jax.device_get(score(trainer.acting(c)).success)) for c in carries]

    def rates(carries):
        return {str(s): float(np.mean(w)) for s, w in zip(seeds, successes(carries), strict=True)}

    record = {"layouts": evaluation.VALIDATION.name, "episodes": int(keys.shape[0])}
    solved = np.stack(successes(carries))  # (seeds, episodes)
    record["per_seed"] = {str(s): float(np.mean(w)) for s, w in zip(seeds, solved, strict=True)}
    record["success_rate"] = float(np.mean(list(record["per_seed"].values())))
    record["solved_by_some_seed"], record["solved_by_every_seed"] = overlap(solved)
    if epsilons:
        record["per_seed_epsilon"] = {
            str(e): _epsilon_rates(trainer, stacked, seeds, keys, e) for e in epsilons
        }
    if carries[0].policy_ema is not None or carries[0].chosen is not None:
        last_iterate = [c.replace(policy_ema=None, chosen=None) for c in carries]
        record["per_seed_last_iterate"] = rates(last_iterate)
        record["success_rate_last_iterate"] = float(
            np.mean(list(record["per_seed_last_iterate"].values()))
        )
    record["scripted_success_rate"], _ = evaluate_scripted(
        trainer.env, trainer.config.env, keys=keys
    )
    write_json_atomically(os.path.join(folder, "validation.json"), record)
    return record


def overlap(solved) -> tuple[float, float]:
    """(seeds, layouts) bool -> shares of layouts solved by some seed and by every seed."""
    solved = np.asarray(solved, bool)
    return float(np.mean(solved.any(axis=0))), float(np.mean(solved.all(axis=0)))


def _epsilon_rates(trainer, stacked, seeds, keys, epsilon):
    """{seed: success} of each seed's Q network acting epsilon-greedy (DQN and DDQN only)."""
    import dataclasses

    from jaxswarm.eval import fitted_policy
    from jaxswarm.train import make_train

    config = trainer.config
    acting = dataclasses.replace(
        config.learner,
        epsilon_start=max(epsilon, config.learner.epsilon_start),
        epsilon_end=epsilon,
    )
    noisy = make_train(dataclasses.replace(config, **{config.algo: acting}))
    params = noisy.env.check_params(config.env)

    def play_one(carry):
        policy = fitted_policy(noisy, carry, noisy.env, stochastic=True)
        return evaluation.outcomes(noisy.env, params, policy, keys, stochastic=True).success

    play = jax.jit(jax.vmap(play_one))
    # The learner's step is past the decay, so its epsilon is `epsilon_end`.
    rates = np.asarray(jax.device_get(play(stacked))).mean(axis=-1)
    return {str(s): float(r) for s, r in zip(seeds, rates, strict=True)}


def _epsilons(text):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of numbers"
        ) from None
    if not all(0.0 < v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: every epsilon must be in (0, 1]")
    return values


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="jaxswarm.run output folders")
    parser.add_argument(
        "--epsilons", type=_epsilons, default=[], help="also act epsilon-greedy (DQN, DDQN)"
    )
    args = parser.parse_args(argv)
    for folder in args.runs:
        if not os.path.isfile(os.path.join(folder, "config.json")):
            print(
                f"error: {folder} is not a jaxswarm.run output folder (no config.json)",
                file=sys.stderr,
            )
            return 2
    for folder in args.runs:
        with open(os.path.join(folder, "config.json")) as f:
            algo = json.load(f)["config"]["algo"]
        if args.epsilons and algo not in ("dqn", "ddqn"):
            print(
                f"error: --epsilons is for DQN and DDQN runs; {folder} is {algo}", file=sys.stderr
            )
            return 2
    for folder in args.runs:
        r = validate(folder, args.epsilons)
        seeds = " / ".join(f"{100 * v:.1f}" for v in r["per_seed"].values())
        line = f"{folder}: validation {100 * r['success_rate']:.1f}% ({seeds})"
        if "per_seed_last_iterate" in r:
            last = " / ".join(f"{100 * v:.1f}" for v in r["per_seed_last_iterate"].values())
            line += f"; last iterate {100 * r['success_rate_last_iterate']:.1f}% ({last})"
        line += (
            f"; solved by some seed {100 * r['solved_by_some_seed']:.1f}%, by every seed "
            f"{100 * r['solved_by_every_seed']:.1f}%"
        )
        for e, per_seed in r.get("per_seed_epsilon", {}).items():
            line += f"; epsilon {e}: {100 * np.mean(list(per_seed.values())):.1f}%"
        print(f"{line}; scripted {100 * r['scripted_success_rate']:.1f}%", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
