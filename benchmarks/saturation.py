"""How often saved DDPG/TD3 actors sit exactly at their action bound, seed by seed.

    python -m benchmarks.saturation RUN_DIR [RUN_DIR ...] [--layouts 64] [--ticks 600] [--at-init]

For each `jaxswarm.run --out` folder of a continuous-action learner, every seed's reported greedy
policy plays the first `--layouts` layouts of `evaluation.VALIDATION` (never a test set) for up
to `--ticks` ticks each. It counts the action components (one robot's change of one wheel) that
are saturated, within `SATURATED` of the bound (units of the bound): there tanh passes a
gradient under 2e-3 of its slope at zero, so the critic's gradient barely reaches the actor
(learners/ddpg.py, `actor_preactivation_penalty`); and those exactly at the bound in float32,
where it passes none. A seed whose actions are nearly all saturated is "stuck": it drives the
same wheel changes whatever it sees.
Writes RUN_DIR/saturation.json and prints one line per seed. With `--at-init` it measures each
seed's actor as its run began instead (from config.json alone; RUN_DIR/saturation_at_init.json):
whether a stuck seed started at the bound or was driven there by training.
"""

import argparse
import os
import sys

import jax
import jax.numpy as jnp

from benchmarks.common import first_folder_without
from jaxswarm import evaluation
from jaxswarm.analysis import load_run
from jaxswarm.files import write_json_atomically

# Saturated: |action| within this of the bound (units of the bound), |pre-activation| > 3.8.
SATURATED = 1e-3
# A seed is stuck when at least this share of its action components is saturated.
STUCK_SHARE = 0.99


def pinned_actions(trainer, carry, keys, ticks: int):
    """-> (saturated, pinned, played): action components within `SATURATED` of the bound,
    exactly at it, and all components, over the ticks before each episode's end."""
    env, params = trainer.env, trainer.config.env
    policy = trainer.policy(carry)
    bound = params.max_wheel_delta
    obs, state = jax.vmap(lambda k: env.reset(k, params))(keys)
    team = jax.vmap(lambda s: env.team_view(s, params))(state)
    playing = jnp.ones(keys.shape[0], bool)

    def tick(carry, _):
        obs, state, team, playing = carry
        action = jax.vmap(policy)(obs, team)  # (E, N, 2)
        magnitude = jnp.abs(action)
        saturated = jnp.sum(magnitude >= bound * (1 - SATURATED), axis=(1, 2))
        pinned = jnp.sum(magnitude == bound, axis=(1, 2))
        obs, state, _, terminated, truncated, info = jax.vmap(
            lambda s, a: env.step_no_reset(s, a, params)
        )(state, action)
        counted = tuple(jnp.where(playing, n, 0) for n in (saturated, pinned, action[0].size))
        playing = playing & ~(terminated | truncated)
        return (obs, state, info.final_team, playing), counted

    _, counts = jax.lax.scan(tick, (obs, state, team, playing), None, length=ticks)
    return tuple(jnp.sum(n) for n in counts)


def saturation(folder: str, layouts: int = 64, ticks: int = 600, at_init: bool = False) -> dict:
    trainer, stacked, seeds = load_run(folder, at_init)
    config = trainer.config
    if config.discrete:
        raise ValueError(f"{folder}: a {config.algo} run has discrete actions, no bound to sit at")
    keys = evaluation.layout_keys(evaluation.VALIDATION, layouts)
    count = jax.jit(lambda c: pinned_actions(trainer, c, keys, ticks))
    per_seed = {}
    for i, seed in enumerate(seeds):
        carry = jax.tree.map(lambda x, i=i: x[i], stacked)
        saturated, pinned, played = (int(n) for n in jax.device_get(count(carry)))
        share = saturated / max(played, 1)
        per_seed[str(seed)] = {
            "saturated_share": share,
            "pinned_share": pinned / max(played, 1),
            "stuck": share >= STUCK_SHARE,
        }
    return {
        "run": folder,
        "algo": config.algo,
        "method": config.method,
        "obstacles": config.obstacles,
        "robots": config.num_robots,
        "layouts": f"the first {layouts} of {evaluation.VALIDATION.name}",
        "ticks": ticks,
        "actors": "as each run began" if at_init else "the reported greedy policies",
        "saturated_within": SATURATED,
        "stuck_share": STUCK_SHARE,
        "per_seed": per_seed,
        "command": "python -m benchmarks.saturation " + folder + (" --at-init" if at_init else ""),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="jaxswarm.run output folders (DDPG or TD3)")
    parser.add_argument("--layouts", type=int, default=64, help="validation layouts (default 64)")
    parser.add_argument("--ticks", type=int, default=600, help="ticks per layout (default 600)")
    parser.add_argument(
        "--at-init", action="store_true", help="each seed's actor as its run began, untrained"
    )
    args = parser.parse_args(argv)
    for name, value in (("--layouts", args.layouts), ("--ticks", args.ticks)):
        if value < 1:
            print(f"error: {name} {value} is out of range; allowed >= 1", file=sys.stderr)
            return 2
    if not args.at_init and first_folder_without(args.runs, "checkpoints/") is not None:
        return 2
    if first_folder_without(args.runs, "config.json") is not None:
        return 2
    for folder in args.runs:
        try:
            record = saturation(folder, args.layouts, args.ticks, args.at_init)
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        name = "saturation_at_init.json" if args.at_init else "saturation.json"
        write_json_atomically(os.path.join(folder, name), record)
        for seed, row in record["per_seed"].items():
            stuck = ": stuck at the bound" if row["stuck"] else ""
            print(
                f"{folder} seed {seed}: {row['saturated_share']:.0%} of actions saturated, "
                f"{row['pinned_share']:.0%} exactly at the bound{stuck}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
