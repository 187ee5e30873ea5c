"""Evaluate a saved run's final policy on other layouts, obstacles, swarm sizes or failures.

    python -m jaxswarm.eval RUN_DIR                          # the 100 test layouts again
    python -m jaxswarm.eval RUN_DIR --obstacles 4 --robots 6 --failures
    python -m jaxswarm.eval RUN_DIR --layout-seed 7 --episodes 500 --stochastic
    python -m jaxswarm.eval RUN_DIR --physics mjx            # the same layouts under MuJoCo MJX

Every seed of the run plays the same layouts: the paper's test layouts (`--episodes` of them
from the test seed), or `--episodes` layouts drawn from `--layout-seed`. `--stochastic` acts
as in training, with the exploration noise the run ended with. Writes
RUN_DIR/eval-<settings>.json in eval.json's schema (with the settings and the scripted
controller's score on the same layouts) and prints one line. Mistakes exit 2 with one line.
"""

import os
import sys

from jaxswarm import compile_cache
from jaxswarm.files import write_json_atomically
from jaxswarm.run import USAGE_ERROR, OneLineParser, UsageError

OBSTACLES = ("0", "2", "4", "gate")
PHYSICS = ("planar", "mjx")
MAX_ROBOTS = 16


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="python -m jaxswarm.eval", description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a `python -m jaxswarm.run --out` folder")
    parser.add_argument("--obstacles", default=None, help="0, 2, 4 or gate (default: the run's)")
    parser.add_argument("--robots", type=int, default=None, help="robots (default: the run's)")
    parser.add_argument("--failures", action="store_true", help="robots may fail mid-episode")
    parser.add_argument("--episodes", type=int, default=100, help="layouts to play (100)")
    parser.add_argument(
        "--layout-seed", type=int, default=None, help="draw the layouts from this seed"
    )
    parser.add_argument(
        "--stochastic", action="store_true", help="act with the training exploration noise"
    )
    parser.add_argument(
        "--physics", default="planar", help="planar (the training physics) or mjx (MuJoCo MJX)"
    )
    compile_cache.add_argument(parser)
    return parser


def check_args(args):
    """Every mistake that needs no JAX, found before anything compiles."""
    if not os.path.isfile(os.path.join(args.run, "config.json")):
        raise UsageError(f"{args.run!r} is not a run folder: it has no config.json")
    if not os.path.isdir(os.path.join(args.run, "checkpoints")):
        raise UsageError(f"{args.run!r} has no checkpoints/ folder: nothing to evaluate")
    if args.obstacles is not None and args.obstacles not in OBSTACLES:
        raise UsageError(
            f"--obstacles {args.obstacles!r} is not allowed; choose one of {OBSTACLES}"
        )
    if args.robots is not None and not 1 <= args.robots <= MAX_ROBOTS:
        raise UsageError(f"--robots {args.robots} is out of range; allowed 1..{MAX_ROBOTS}")
    if args.physics not in PHYSICS:
        raise UsageError(f"--physics {args.physics!r} is not allowed; choose one of {PHYSICS}")
    if not 1 <= args.episodes <= 100_000:
        raise UsageError(f"--episodes {args.episodes} is out of range; allowed 1..100000")
    if args.layout_seed is not None and not 0 <= args.layout_seed < 2**32:
        raise UsageError(f"--layout-seed {args.layout_seed} is out of range; allowed 0..2**32-1")


def settings_name(
    obstacles, robots, failures, episodes, layout_seed, stochastic, physics="planar"
) -> str:
    layouts = f"test{episodes}" if layout_seed is None else f"seed{layout_seed}x{episodes}"
    parts = [f"obstacles{obstacles}", f"robots{robots}"]
    parts += ["failures"] if failures else []
    parts += [layouts] + (["stochastic"] if stochastic else [])
    parts += [] if physics == "planar" else [physics]
    return "eval-" + "-".join(parts) + ".json"


def fitted_policy(trainer, carry, env, stochastic=False):
    """A trained carry's greedy (or, if `stochastic`, exploring) policy, fitted to `env`'s swarm
    size: any N for IC and GSP.

    IC's input does not depend on N. GSP's network reads the first N broadcasts it was trained
    on, padded with zeros when there are fewer robots (extra robots are not heard). GK's input
    has 4 (N - 1) values, so a GK policy runs only with the N it learned with.
    """
    import jax.numpy as jnp

    config = trainer.config
    trained, num_robots = config.num_robots, env.num_robots
    if config.method == "gk" and num_robots != trained:
        raise ValueError(f"a GK policy reads 4 (N - 1) values: it runs only with {trained} robots")

    def fit(team):
        broadcast = team.broadcast
        if num_robots >= trained:
            return team.replace(broadcast=broadcast[:trained])
        return team.replace(broadcast=jnp.pad(broadcast, (0, trained - num_robots)))

    if stochastic:
        base = trainer.exploring_policy(carry)
        return lambda key, obs, team: base(key, obs, fit(team))
    base = trainer.policy(carry)
    return lambda obs, team: base(obs, fit(team))


def evaluate_policy(trainer, carry, env, params, keys, stochastic=False):
    """`fitted_policy`'s episodes on the layouts of `keys` -> EpisodeResult, with paths."""
    from jaxswarm import evaluation

    policy = fitted_policy(trainer, carry, env, stochastic)
    return evaluation.evaluate(env, params, policy, keys, stochastic)


def run(args) -> dict:
    import jax
    import numpy as np

    from jaxswarm import evaluation
    from jaxswarm.analysis import load_run
    from jaxswarm.baseline import evaluate_scripted
    from jaxswarm.envs import make_transport

    try:
        trainer, stacked, seeds = load_run(args.run)
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise UsageError(f"cannot load the run in {args.run!r}: {error}") from None
    config = trainer.config
    obstacles = config.obstacles if args.obstacles is None else args.obstacles
    robots = config.num_robots if args.robots is None else args.robots
    params = config.env.replace(failures=args.failures or config.env.failures)
    try:
        env = make_transport(robots, obstacles, args.physics)
        params = env.check_params(params)
    except ValueError as error:
        raise UsageError(str(error)) from None
    if args.layout_seed is None:
        keys = evaluation.test_keys(args.episodes)
    else:
        layouts = evaluation.LayoutSet(
            f"seed {args.layout_seed}", args.layout_seed, evaluation.TEST_STREAM, args.episodes
        )
        keys = evaluation.layout_keys(layouts)
    if config.method == "gk" and robots != config.num_robots:
        raise UsageError(
            f"--robots {robots}: a GK policy runs only with {config.num_robots} robots"
        )

    @jax.jit
    def score(carry):
        """(episodes,) bool: scores only, so the queue of episodes, not the paths."""
        policy = fitted_policy(trainer, carry, env, args.stochastic)
        return evaluation.outcomes(env, params, policy, keys, args.stochastic).success

    per_seed = [
        float(np.mean(jax.device_get(score(jax.tree.map(lambda x, i=i: x[i], stacked)))))
        for i in range(len(seeds))
    ]
    mean, low, high = evaluation.success_interval(per_seed)
    scripted, _ = evaluate_scripted(env, params, keys=keys)
    report = {
        "success_rate": mean,
        "ci95": [low, high],
        "episodes": args.episodes,
        "per_seed": dict(zip(map(str, seeds), per_seed, strict=True)),
        "scripted_success_rate": scripted,
        "algo": config.algo,
        "method": config.method,
        "obstacles": obstacles,
        "robots": robots,
        "failures": bool(params.failures),
        "layout_seed": evaluation.TEST_SEED if args.layout_seed is None else args.layout_seed,
        "stochastic": args.stochastic,
        "physics": args.physics,
        "trained_on": {"obstacles": config.obstacles, "robots": config.num_robots},
    }
    name = settings_name(
        obstacles, robots, params.failures, args.episodes, args.layout_seed, args.stochastic,
        args.physics,
    )  # fmt: skip
    path = os.path.join(args.run, name)
    try:
        write_json_atomically(path, report)
    except OSError as error:
        raise UsageError(f"cannot write {path}: {error.strerror}") from None
    print(
        f"{config.algo.upper()}-{config.method.upper()} on obstacles {obstacles}, {robots} robots"
        f"{', failures' if params.failures else ''}"
        f"{', exploring' if args.stochastic else ''}"
        f"{', MJX physics' if args.physics == 'mjx' else ''}: {mean:.1%} success on "
        f"{args.episodes} layouts (95% CI {low:.1%}-{high:.1%} over {len(seeds)} seed(s)); "
        f"scripted {scripted:.1%}; wrote {path}"
    )
    return report


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        check_args(args)
        try:
            compile_cache.start(args.compile_cache)
        except ValueError as error:
            raise UsageError(str(error)) from None
        run(args)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return USAGE_ERROR
    return 0


if __name__ == "__main__":
    sys.exit(main())
