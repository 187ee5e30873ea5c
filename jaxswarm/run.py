"""Command line: train (or evaluate the scripted baseline) and write results.

    python -m jaxswarm.run                       # DDQN + GSP on 2 cylinders, the strong preset
    python -m jaxswarm.run --preset fast         # the paper grid's shorter preset
    python -m jaxswarm.run --algo dqn --method ic --obstacles 4 --seeds 3
    python -m jaxswarm.run --preset paper --steps 20000
    python -m jaxswarm.run --set td3.gamma=0.995 --set env.max_wheel_delta=0.5
    python -m jaxswarm.run --algo scripted       # the non-learning baseline only
    python -m jaxswarm.run --algo brax-ppo       # brax's PPO, one centralised policy (CTCE)
    python -m jaxswarm.run --out runs/a --resume # carry on from the last checkpoint

Writes into --out: config.json, metrics.jsonl (one line per chunk), eval.json, learning_curve.png,
trajectories.png and checkpoints/.
"""

import argparse
import datetime
import functools
import json
import os
import sys
import time

from jaxswarm import compile_cache, files

USAGE_ERROR = 2


class UsageError(Exception):
    """A mistake in the command line or its files: reported in one line, exit code 2."""


class OneLineParser(argparse.ArgumentParser):
    """argparse's own mistakes (an unknown flag, a missing value, a bad int) as UsageError."""

    def error(self, message):
        raise UsageError(message)


class NonFiniteLoss(Exception):
    """A loss became NaN or inf: the run stops on one line, exit code 3, its last checkpoint
    the newest."""


NON_FINITE = 3


def _first_nonfinite_tick(trainer, carries, ticks):
    """Replays a chunk from its start carries one tick at a time: (tick, loss name, seed
    index, value) of the first non-finite loss. The replay is exact: same keys, same ticks."""
    import jax
    import numpy as np

    one_tick = jax.jit(lambda c: trainer.run_chunk(c, 1))
    for _ in range(ticks):
        carries = [one_tick(c) for c in carries]
        for index, c in enumerate(carries):
            for name, value in (("TD loss", c.stats.loss), ("GSP loss", c.stats.gsp_loss)):
                if not np.isfinite(float(value)):
                    return int(c.tick), name, index, float(value)
    raise AssertionError("the replayed chunk has no non-finite loss")  # not a user's mistake


# A checkpoint of the default run's carry is about 30 MB, and writing it cost 1.2 s a chunk on a
# slow day, over 10% of a 3 s chunk on a fast one. Saving at most every 30 s loses at most that
# much training to a crash; a resumed run is exact from any checkpoint.
CHECKPOINT_EVERY_S = 30.0


def build_parser():
    parser = OneLineParser(prog="python -m jaxswarm.run", description=__doc__.splitlines()[0])
    # DDQN by default: on 2 cylinders it led DQN on the validation layouts, seed by seed, in
    # about the same minutes (README.md, "Why DDQN by default").
    parser.add_argument(
        "--algo",
        default="ddqn",
        help="ddqn (default), dqn, ddpg, td3, scripted, or brax-ppo / brax-sac (brax's trainers "
        "on one centralised policy; see jaxswarm.brax_train)",
    )
    parser.add_argument("--method", default="gsp", help="ic, gk or gsp (not for brax-*)")
    parser.add_argument("--obstacles", default="2", help="0, 2, 4 or gate")
    parser.add_argument("--robots", type=int, default=4)
    parser.add_argument("--failures", action="store_true", help="the resilience study's failures")
    parser.add_argument("--steps", type=int, default=None, help="training ticks (of the batch)")
    parser.add_argument("--envs", type=int, default=None, help="environments stepped together")
    parser.add_argument("--seeds", type=int, default=1, help="seeds, trained one after another")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--preset", default="strong", help="strong (default), fast or paper")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="any config field, e.g. td3.gamma=0.995 or env.max_wheel_delta=0.5",
    )
    parser.add_argument("--out", default=None, help="output folder (default runs/<timestamp>)")
    parser.add_argument("--resume", action="store_true", help="continue from --out's checkpoint")
    parser.add_argument(
        "--eval-episodes", type=int, default=100, help="the paper's test layouts used (100)"
    )
    parser.add_argument(
        "--eval-large",
        type=int,
        default=1000,
        help="layouts of the second, larger test set (1000; 0 skips it)",
    )
    parser.add_argument(
        "--shard-envs",
        action="store_true",
        help="spread each seed's environments over all devices (default: seeds round robin)",
    )
    parser.add_argument(
        "--coordinator",
        default=None,
        metavar="HOST:PORT",
        help="one run over several processes with jax.distributed (jaxswarm.distributed)",
    )
    parser.add_argument("--num-processes", type=int, default=1, help="with --coordinator")
    parser.add_argument("--process-id", type=int, default=0, help="with --coordinator")
    parser.add_argument(
        "--checkpoint-every",
        type=float,
        default=CHECKPOINT_EVERY_S,
        metavar="SECONDS",
        help=f"save a checkpoint after the first chunk that ends this long after the last one "
        f"({CHECKPOINT_EVERY_S:g}; 0: every chunk; the end of training is always saved)",
    )
    compile_cache.add_argument(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def _check_run_args(args):
    """The checks every training command line shares, before anything is built."""
    from jaxswarm.config import PRESETS

    if args.preset not in PRESETS:
        raise UsageError(f"--preset {args.preset!r} is not one of {sorted(PRESETS)}")
    if args.seeds < 1:
        raise UsageError(f"--seeds {args.seeds} is out of range; allowed >= 1")
    if args.steps is not None and args.steps < 0:
        raise UsageError(f"--steps {args.steps} is out of range; allowed >= 0")
    if args.eval_episodes < 1:
        raise UsageError(f"--eval-episodes {args.eval_episodes} is out of range; allowed >= 1")
    if args.eval_large < 0:
        raise UsageError(f"--eval-large {args.eval_large} is out of range; allowed >= 0")
    if not args.checkpoint_every >= 0:  # NaN too
        raise UsageError(
            f"--checkpoint-every {args.checkpoint_every} is out of range; allowed >= 0 seconds"
        )


def _config_fields(args, fields):
    """`fields` with --steps, --envs, --failures and every --set FIELD=VALUE added."""
    fields = dict(fields)
    if args.steps is not None:
        fields["total_ticks"] = args.steps
    if args.envs is not None:
        fields["num_envs"] = args.envs
    if args.failures:
        fields["env.failures"] = True
    for item in args.set:
        name, sep, value = item.partition("=")
        if not sep:
            raise UsageError(f"--set {item!r} must look like FIELD=VALUE")
        fields[name.strip()] = value.strip()
    return fields


def _check_env_params(config):
    """The environment's own checks of `config.env`, naming each field as --set writes it."""
    from jaxswarm.envs import CollectiveTransport

    try:
        CollectiveTransport(config.num_robots, config.obstacles).check_params(config.env)
    except (ValueError, TypeError) as error:
        raise UsageError(f"env.{error}") from None


def make_config(args, algo=None):
    from jaxswarm.config import PRESETS

    _check_run_args(args)
    fields = _config_fields(
        args,
        {
            "algo": algo or args.algo,
            "method": args.method,
            "obstacles": args.obstacles,
            "num_robots": args.robots,
        },
    )
    try:
        config = PRESETS[args.preset](**fields)
    except (ValueError, TypeError) as error:
        raise UsageError(str(error)) from None
    _check_env_params(config)
    return config


RECENT_CHUNKS = 5  # the progress bar's training success pools this many chunks


def recent_training_success(rows, num_chunks=RECENT_CHUNKS):
    """(rate, low, high, episodes) over the last chunks' finished episodes, or None.

    One chunk holds about one episode per environment, too few for a rate worth showing;
    pooling a few chunks and giving an interval says how far to
    trust it (Wilson's 95% interval, which stays honest at 0% and 100%). The rate is of the
    exploring policy, on fresh random layouts.
    """
    recent = rows[-num_chunks:]
    episodes = sum(sum(r["episodes"]) for r in recent)
    if episodes == 0:
        return None
    rate = sum(r["train_success"] * sum(r["episodes"]) for r in recent) / episodes
    z2 = 1.96**2 / episodes
    centre = (rate + z2 / 2) / (1 + z2)
    half = (z2 * rate * (1 - rate) + z2**2 / 4) ** 0.5 / (1 + z2)
    return rate, centre - half, centre + half, episodes


def _progress(done, start_done, total, start, stats_line):
    """One line, redrawn: ticks, ticks per second, time left, recent training success."""
    elapsed = time.time() - start
    rate = (done - start_done) / elapsed if elapsed > 0 else 0.0
    left = (total - done) / rate if rate > 0 else float("nan")
    width = 28
    filled = int(width * done / max(total, 1))
    bar = "#" * filled + "-" * (width - filled)
    sys.stderr.write(
        f"\r[{bar}] {done}/{total} ticks  {rate:,.0f} ticks/s  left {left:,.0f}s  {stats_line}   "
    )
    sys.stderr.flush()


def run_scripted(args, out):
    import jax
    import numpy as np

    from jaxswarm import evaluation, plots
    from jaxswarm.baseline import evaluate_scripted, scripted_policy
    from jaxswarm.envs import CollectiveTransport

    # The scripted controller learns nothing: the config only carries the environment's fields.
    config = make_config(args, algo="td3")
    env = CollectiveTransport(config.num_robots, config.obstacles)
    params = config.env
    capacity = max(args.eval_episodes, args.eval_large)
    rate, result = evaluate_scripted(env, params, args.eval_episodes, capacity=capacity)
    drawn = evaluation.test_keys(args.eval_episodes)[: plots.TRAJECTORIES_DRAWN]
    policy = scripted_policy(params)
    paths = jax.jit(lambda k: evaluation.evaluate(env, params, policy, k))(drawn)
    report = {
        "policy": "scripted",
        "obstacles": config.obstacles,
        "num_robots": config.num_robots,
        "success_rate": rate,
        "episodes": args.eval_episodes,
        "mean_length": float(np.mean(np.asarray(result.length))),
    }
    if args.eval_large:
        keys = evaluation.layout_keys(evaluation.TEST_1000, args.eval_large)
        report["episodes_1000"] = args.eval_large
        report["success_rate_1000"], _ = evaluate_scripted(
            env, params, keys=keys, capacity=capacity
        )
    files.write_json_atomically(os.path.join(out, "eval.json"), report)
    plots.save_trajectories(
        os.path.join(out, "trajectories.png"),
        paths,
        paths.layout,
        params,
        title=f"scripted controller, obstacles {config.obstacles}: {rate:.0%} of test layouts",
    )
    print(
        f"scripted controller: {rate:.0%} success on {args.eval_episodes} test layouts "
        f"(obstacles {config.obstacles}); wrote {out}"
    )


def brax_config_from_args(args):
    """The BraxConfig of the command line: the preset's environment, then --set on top."""
    from jaxswarm.brax_train import brax_config
    from jaxswarm.config import PRESETS

    _check_run_args(args)
    if args.method != "gsp":
        raise UsageError(
            f"--method {args.method!r} is for the A-CTDE learners; {args.algo} trains one "
            "centralised policy (leave --method out)"
        )
    fields = _config_fields(
        args, {"algo": args.algo, "obstacles": args.obstacles, "num_robots": args.robots}
    )
    try:
        config = brax_config(PRESETS[args.preset]().env, **fields)
    except (ValueError, TypeError) as error:
        raise UsageError(str(error)) from None
    _check_env_params(config)
    return config


def run_brax(args, out):
    """brax's PPO or SAC, seed after seed, then the same greedy evaluation as every run."""
    import jax
    import numpy as np

    from jaxswarm import brax_train, evaluation, plots
    from jaxswarm.baseline import evaluate_scripted

    if args.resume:
        raise UsageError(f"--resume is not available for {args.algo}: brax's trainers keep no "
                         "resumable state here; start the run again")  # fmt: skip
    config = brax_config_from_args(args)
    seeds = list(range(args.seed, args.seed + args.seeds))
    files.write_json_atomically(
        os.path.join(out, "config.json"),
        {"config": config.to_dict(), "seeds": len(seeds), "first_seed": args.seed,
         "preset": args.preset},
    )  # fmt: skip
    name = f"{args.algo.upper()} (CTCE)"
    print(
        f"training {name} on obstacles {config.obstacles}, {config.num_robots} robots, "
        f"{config.num_envs} envs, {len(seeds)} seed(s), {config.total_ticks} ticks; writing {out}",
        flush=True,
    )
    env = brax_train.make_env(config)
    test_keys = evaluation.test_keys(args.eval_episodes)
    large_keys = evaluation.layout_keys(evaluation.TEST_1000, args.eval_large or None)
    metrics_path = os.path.join(out, "metrics.jsonl")
    capacity = max(args.eval_episodes, args.eval_large)
    rows, per_seed, per_seed_1000 = [], [], []
    start = time.time()
    total = config.total_ticks * len(seeds)
    for index, seed in enumerate(seeds):
        done_before = index * config.total_ticks

        def progress_fn(step, metrics, seed=seed, done_before=done_before):
            row = {"seed": seed, **brax_train.progress_row(step, metrics, config.num_envs, start)}
            rows.append(row)
            files.write_lines_atomically(metrics_path, rows)
            if not args.no_progress:
                line = f"seed {seed}"
                if "episode_success" in row:
                    line += (f": greedy on {config.num_eval_envs} fresh layouts "
                             f"{row['episode_success']:.0%}")  # fmt: skip
                _progress(min(done_before + row["tick"], total), 0, total, start, line)

        if not args.no_progress:
            sys.stderr.write(f"compiling brax's trainer for seed {seed}...\n")
        make_policy, params, _ = brax_train.train(config, seed, progress_fn)
        brax_train.save_policy(os.path.join(out, "policies", f"seed_{seed}"), params)
        # The test and the 1000 layouts share one compile (evaluation.padded).
        score = jax.jit(functools.partial(brax_train.score_policy, env, make_policy))

        def success_rate(keys, params=params, score=score):
            outcome = score(params, evaluation.padded(keys, capacity), keys.shape[0])
            return float(np.mean(jax.device_get(outcome.success)[: keys.shape[0]]))

        per_seed.append(success_rate(test_keys))
        if args.eval_large:
            per_seed_1000.append(success_rate(large_keys))
        if index == 0:  # the trajectories picture: its first episodes, with their paths
            draw = jax.jit(functools.partial(brax_train.evaluate_policy, env, make_policy))
            first_paths = jax.device_get(draw(params, test_keys[: plots.TRAJECTORIES_DRAWN]))
    train_wall_s = time.time() - start
    if not args.no_progress:
        sys.stderr.write("\n")

    mean, low, high = evaluation.success_interval(per_seed)
    scripted_rate, _ = evaluate_scripted(
        env.transport, config.env, args.eval_episodes, capacity=capacity
    )
    report = {
        "success_rate": mean,
        "ci95": [low, high],
        "episodes": args.eval_episodes,
        "per_seed": dict(zip(map(str, seeds), per_seed, strict=True)),
        "scripted_success_rate": scripted_rate,
        "train_wall_s": train_wall_s,
        "algo": config.algo,
        "method": "ctce",
        "obstacles": config.obstacles,
        # brax rounds the budget up to whole training epochs: the ticks it took.
        "ticks": max((r["tick"] for r in rows), default=0),
        "num_devices": 1,
    }
    if args.eval_large:
        mean_1000, low_1000, high_1000 = evaluation.success_interval(per_seed_1000)
        report.update(
            episodes_1000=args.eval_large,
            success_rate_1000=mean_1000,
            ci95_1000=[low_1000, high_1000],
            per_seed_1000=dict(zip(map(str, seeds), per_seed_1000, strict=True)),
            scripted_success_rate_1000=evaluate_scripted(
                env.transport, config.env, keys=large_keys, capacity=capacity
            )[0],
        )
    files.write_json_atomically(os.path.join(out, "eval.json"), report)
    plots.save_learning_curve(os.path.join(out, "learning_curve.png"), rows, title=name)
    plots.save_trajectories(
        os.path.join(out, "trajectories.png"), first_paths, first_paths.layout, config.env,
        title=f"{name}, seed {seeds[0]}",
    )  # fmt: skip
    print(
        f"success on {args.eval_episodes} test layouts: {mean:.0%} (95% CI {low:.0%}-{high:.0%} "
        f"over {len(seeds)} seed(s)); scripted controller {scripted_rate:.0%}; wrote {out}"
    )


def _selection_due(config, chunks_done: int, done: int) -> bool:
    """Whether the chunk ending at tick `done` is one the selection layouts score (besides the
    last, which always is)."""
    return chunks_done % config.select_every == 0 and done >= config.select_from


def _drop_rows_after(metrics_path, tick):
    """Keeps the metrics rows up to `tick`: a run killed after writing a chunk's row but before
    its checkpoint redoes that chunk on resume and must not log it twice."""
    if not os.path.isfile(metrics_path):
        return
    with open(metrics_path) as f:
        lines = f.readlines()

    def keep(line):
        try:
            return json.loads(line)["tick"] <= tick
        except (ValueError, KeyError, TypeError):  # a row cut short by a kill
            return False

    kept = [line for line in lines if keep(line)]
    if len(kept) < len(lines):
        files.write_text_atomically(metrics_path, "".join(kept))


def _read_rows(metrics_path):
    if not os.path.isfile(metrics_path):
        return []
    with open(metrics_path) as f:
        return [json.loads(line) for line in f if line.strip()]


def _recent_line(rows, record):
    recent = recent_training_success(rows)
    line = f"reward {record['mean_reward']:.3f}"
    if recent is not None:
        rate, low, high, episodes = recent
        line = (
            f"exploring: success {rate:.0%} ({low:.0%}-{high:.0%}, last {episodes} episodes)  "
            + line
        )
    if "eval_success" in record:
        line += f"  greedy on test layouts {record['eval_success']:.0%}"
    if "select_per_seed" in record:
        scores = record["select_per_seed"]
        line += f"  on selection layouts {sum(scores) / len(scores):.0%}"
    return line


def run_training(args, out):
    import jax
    import numpy as np

    from jaxswarm import checkpoint, devices, evaluation, plots
    from jaxswarm.baseline import evaluate_scripted
    from jaxswarm.config import TrainConfig
    from jaxswarm.train import evaluate_carry, make_train

    config_path = os.path.join(out, "config.json")
    if args.resume:
        if not os.path.isfile(config_path):
            raise UsageError(f"--resume: no {config_path}; is --out the folder of an earlier run?")
        try:
            with open(config_path) as f:
                saved = json.load(f)
            config = checkpoint.config_from_dict(TrainConfig, saved["config"])
            num_seeds, first_seed = saved["seeds"], saved["first_seed"]
        except (OSError, KeyError, ValueError, TypeError) as error:
            raise UsageError(f"--resume: cannot read {config_path}: {error}") from None
    else:
        earlier = checkpoint.steps(os.path.join(out, "checkpoints"))
        if earlier:
            # Training afresh beside them would overwrite the run's config and metrics while
            # its checkpoints stay newer than any this run writes.
            raise UsageError(
                f"--out {out} holds an earlier run's checkpoints (the newest at tick "
                f"{earlier[0]}); continue it with --resume, or give another --out"
            )
        config = make_config(args)
        num_seeds, first_seed = args.seeds, args.seed
        files.write_json_atomically(
            config_path,
            {
                "config": config.to_dict(),
                "seeds": num_seeds,
                "first_seed": first_seed,
                "preset": args.preset,
            },
        )

    trainer = make_train(config)
    seeds = list(range(first_seed, first_seed + num_seeds))
    # Seeds run one after another through one compiled single-seed program, so seed i of
    # --seeds N is bit-identical to --seed i alone. Vmapping them would cost no less on a CPU
    # (the updates dominate) but rounds batched matrix products differently, and RL amplifies
    # a last-bit difference into a different policy.
    init = jax.jit(trainer.init)
    chunk_ticks = min(config.chunk_ticks, max(config.total_ticks, 1))
    run_chunk = jax.jit(lambda c: trainer.run_chunk(c, chunk_ticks), donate_argnums=0)

    test_keys = evaluation.test_keys(args.eval_episodes)
    # Every score of the run (test layouts, selection layouts, the 1000) goes through one
    # compiled evaluation: sets are padded to the largest, and carries made alike by `acting`.
    capacity = max(args.eval_episodes, args.eval_large, config.select_layouts)
    score = jax.jit(trainer.score)

    def successes(carry, keys, live=False):
        """-> (len(keys),) bool: the greedy policy of `carry` (its live one, not the chosen
        one, when `live`) on the layouts of `keys`."""
        acting = trainer.acting(carry.replace(chosen=None) if live else carry)
        outcome = score(acting, evaluation.padded(keys, capacity), keys.shape[0])
        return np.asarray(jax.device_get(outcome.success))[: keys.shape[0]]

    keep = jax.jit(trainer.keep)

    def select(carry):
        """Trainer.select in its two halves: the score from the shared evaluation, then keep."""
        success = successes(carry, trainer.selection_keys, live=True)
        selection_score = np.mean(success, dtype=np.float32)
        return keep(carry, selection_score), selection_score

    if args.shard_envs:
        # Each seed's environments split over every device (jaxswarm.devices.shard_envs).
        count = len(jax.local_devices())
        if config.num_envs % count:
            raise UsageError(
                f"--shard-envs: num_envs={config.num_envs} is not a multiple of the {count} devices"
            )

        def place(carries):
            return devices.shard_envs(carries)
    else:
        # One device per seed, round robin (jaxswarm.devices): bit-identical on any count.
        placement = devices.seed_devices(len(seeds))

        def place(carries):
            return devices.place(carries, placement)

    carries = place([init(jax.random.key(seed)) for seed in seeds])
    ckpt_dir = os.path.join(out, "checkpoints")
    metrics_path = os.path.join(out, "metrics.jsonl")
    if args.resume:
        try:
            carries = place(checkpoint.restore(ckpt_dir, carries))
        except FileNotFoundError:  # killed before its first checkpoint: nothing to lose
            print(f"--resume: no checkpoint in {ckpt_dir} yet; training from tick 0", flush=True)
        except ValueError as error:
            raise UsageError(f"--resume: {error}") from None
    done = int(carries[0].tick)
    _drop_rows_after(metrics_path, done)
    saved_tick, saved_at = done, time.time()  # the newest checkpoint (none yet at tick 0)
    total = config.total_ticks
    print(
        f"training {config.algo.upper()}-{config.method.upper()} on obstacles "
        f"{config.obstacles}, {config.num_robots} robots, {config.num_envs} envs, "
        f"{len(seeds)} seed(s), {total} ticks; writing {out}",
        flush=True,
    )
    start = time.time()
    start_done = done
    rows = _read_rows(metrics_path)
    if not args.no_progress:
        sys.stderr.write("compiling the training program...\n")
    while done < total:
        ticks = min(chunk_ticks, total - done)
        step_fn = (
            run_chunk
            if ticks == chunk_ticks
            else jax.jit(lambda c, n=ticks: trainer.run_chunk(c, n))
        )
        chunk_start = time.time()
        carries = [step_fn(c) for c in carries]
        # Per-seed sums stacked on a leading seed axis.
        stats = jax.tree.map(lambda *x: np.stack(x), *jax.device_get([c.stats for c in carries]))
        done = int(carries[0].tick)
        episodes = np.asarray(stats.episodes)
        record = {
            "tick": done,
            "env_steps": done * config.num_envs,
            "wall_s": time.time() - start,
            "chunk_s": time.time() - chunk_start,
            "episodes": episodes.tolist(),
            "train_success": float(np.sum(stats.successes) / max(np.sum(episodes), 1)),
            "mean_reward": float(np.sum(stats.reward) / max(np.sum(stats.attached_ticks), 1)),
            "loss": float(np.sum(stats.loss) / max(np.sum(stats.updates), 1)),
            "gsp_mse": float(
                np.sum(stats.gsp_loss) / max(np.sum(stats.updates), 1) * config.updates_per_tick
            ),
            "gate_opening": float(carries[0].gate_opening),
        }
        chunks_done = done // chunk_ticks
        if config.eval_every and (chunks_done % config.eval_every == 0 or done >= total):
            # Greedy success of every seed on the test layouts, for success-against-time curves.
            rates = [float(np.mean(successes(c, test_keys, live=True))) for c in carries]
            record["eval_success"] = float(np.mean(rates))
            record["eval_per_seed"] = rates
        losses = [record["loss"], record["gsp_mse"]]
        if not all(np.isfinite(losses)):
            # Nothing after the newest checkpoint is kept. From it (or from the start), the
            # chunks whose losses were finite run again whole, exactly as they ran; this chunk
            # then runs one tick at a time to find the tick.
            _drop_rows_after(metrics_path, saved_tick)
            again = [init(jax.random.key(s)) for s in seeds]
            if saved_tick:
                again = checkpoint.restore(ckpt_dir, again)
            for _ in range((done - ticks - saved_tick) // chunk_ticks):
                again = [run_chunk(c) for c in again]
            tick, name, index, value = _first_nonfinite_tick(trainer, again, ticks)
            kept = (
                f"the last good checkpoint (tick {saved_tick}) is kept in {ckpt_dir}"
                if saved_tick
                else "there was no checkpoint yet"
            )
            raise NonFiniteLoss(
                f"the {name} of seed {seeds[index]} became {value} at tick {tick}; training "
                f"stopped and {kept}"
            )
        if config.select_every and (_selection_due(config, chunks_done, done) or done >= total):
            # Early stopping on the selection layouts: each seed keeps its best policy so far.
            carries, scores = map(list, zip(*[select(c) for c in carries], strict=True))
            record["select_per_seed"] = [float(x) for x in scores]
            record["chosen_tick_per_seed"] = [int(c.chosen.tick) for c in carries]
        rows.append(record)
        files.write_lines_atomically(metrics_path, rows)
        if done >= total or time.time() - saved_at >= args.checkpoint_every:
            checkpoint.save(ckpt_dir, done, carries)
            saved_tick, saved_at = done, time.time()
        if not args.no_progress:
            _progress(done, start_done, total, start, _recent_line(rows, record))
    if not args.no_progress:
        sys.stderr.write("\n")

    # Greedy evaluation of every seed on the same test layouts.
    per_seed = [float(np.mean(successes(c, test_keys))) for c in carries]
    mean, low, high = evaluation.success_interval(per_seed)
    scripted_rate, _ = evaluate_scripted(
        trainer.env, config.env, args.eval_episodes, capacity=capacity
    )
    large = {}
    if args.eval_large:  # the second test set: 10 times the layouts, a tenth of the noise
        large = evaluate_large(
            trainer, config, carries, seeds, successes, args.eval_large, capacity
        )
    chosen = {}
    if config.select_every:  # what the chosen policies replaced, for the reader to compare
        last = [float(np.mean(successes(c, test_keys, live=True))) for c in carries]
        names = list(map(str, seeds))
        chosen = {
            "policy": "chosen on the selection layouts",
            "chosen_tick": {s: int(c.chosen.tick) for s, c in zip(names, carries, strict=True)},
            "selection_score": {
                s: float(c.chosen.score) for s, c in zip(names, carries, strict=True)
            },
            "per_seed_last_iterate": dict(zip(names, last, strict=True)),
        }
    report = {
        "success_rate": mean,
        "ci95": [low, high],
        "episodes": args.eval_episodes,
        "per_seed": dict(zip(map(str, seeds), per_seed, strict=True)),
        "scripted_success_rate": scripted_rate,
        "train_wall_s": time.time() - start,
        "algo": config.algo,
        "method": config.method,
        "obstacles": config.obstacles,
        "ticks": done,
        "num_devices": devices.devices_used(carries),
        **devices.host_cpu(),
        # A cache that held the run's programs at its start makes train_wall_s a load's, not a
        # compile's (jaxswarm.compile_cache).
        "compile_cache": getattr(args, "compile_cache_state", None),
        **large,
        **chosen,
    }
    files.write_json_atomically(os.path.join(out, "eval.json"), report)
    plots.save_learning_curve(
        os.path.join(out, "learning_curve.png"),
        rows,
        title=f"{config.algo.upper()}-{config.method.upper()}",
    )
    params = config.env
    # The paths of the first few test episodes of the first seed, for the picture.
    drawn = test_keys[: plots.TRAJECTORIES_DRAWN]
    paths = jax.device_get(jax.jit(lambda c: evaluate_carry(trainer, c, drawn))(carries[0]))
    plots.save_trajectories(
        os.path.join(out, "trajectories.png"),
        paths,
        paths.layout,
        params,
        title=f"{config.algo.upper()}-{config.method.upper()}, seed {seeds[0]}",
    )
    line = (
        f"success on {args.eval_episodes} test layouts: {mean:.0%} "
        f"(95% CI {low:.0%}-{high:.0%} over {len(seeds)} seed(s)); "
        f"scripted controller {scripted_rate:.0%}"
    )
    if large:
        line += (
            f"; on {large['episodes_1000']} more: {large['success_rate_1000']:.1%}, "
            f"scripted {large['scripted_success_rate_1000']:.1%}"
        )
    print(f"{line}; wrote {out}")
    return report


def run_distributed(args, out):
    """This process's block of seeds in its own folder, then all seeds' scores in out/eval.json
    (written by process 0); see jaxswarm.distributed."""
    from jaxswarm import distributed  # before anything that starts JAX's backend

    if args.algo == "scripted" or args.algo.startswith("brax-"):
        raise UsageError(f"--coordinator: --algo {args.algo} runs in one process")
    if not 0 <= args.process_id < args.num_processes:
        raise UsageError(
            f"--process-id {args.process_id} is out of range; allowed 0..{args.num_processes - 1}"
        )
    if not args.resume and args.seeds < args.num_processes:
        raise UsageError(
            f"--seeds {args.seeds} is fewer than --num-processes {args.num_processes}: every "
            "process needs a seed"
        )
    plan_path = os.path.join(out, "distributed.json")
    if args.resume:  # the whole run's seeds; each process's block is in its folder's config
        try:
            with open(plan_path) as f:
                plan = json.load(f)
        except (OSError, ValueError) as error:
            raise UsageError(f"--resume: cannot read {plan_path}: {error}") from None
        if plan["num_processes"] != args.num_processes:
            raise UsageError(f"--resume: the run has {plan['num_processes']} processes, not "
                             f"--num-processes {args.num_processes}")  # fmt: skip
        args.seed, args.seeds = plan["first_seed"], plan["seeds"]
    else:
        plan = {"first_seed": args.seed, "seeds": args.seeds, "num_processes": args.num_processes}
        files.write_json_atomically(plan_path, plan)  # every process writes the same
    distributed.initialize(args.coordinator, args.num_processes, args.process_id)
    from jaxswarm import evaluation

    mine = argparse.Namespace(**vars(args))
    mine.seed, mine.seeds = distributed.seed_block(
        args.seed, args.seeds, args.process_id, args.num_processes
    )
    folder = distributed.process_folder(out, args.process_id)
    _make_writable_folder(folder)
    report = run_training(mine, folder)
    per_seed = distributed.gather_scores("per_seed", report["per_seed"])
    merged = {**report, "per_seed": per_seed, "num_processes": args.num_processes}
    mean, low, high = evaluation.success_interval(list(per_seed.values()))
    merged.update(success_rate=mean, ci95=[low, high])
    if "per_seed_1000" in report:
        per_seed_1000 = distributed.gather_scores("per_seed_1000", report["per_seed_1000"])
        mean, low, high = evaluation.success_interval(list(per_seed_1000.values()))
        merged.update(per_seed_1000=per_seed_1000, success_rate_1000=mean,
                      ci95_1000=[low, high])  # fmt: skip
    merged.pop("train_wall_s")  # each process's own is in its folder
    if args.process_id == 0:
        files.write_json_atomically(os.path.join(out, "eval.json"), merged)
        print(
            f"all {len(per_seed)} seeds over {args.num_processes} processes: "
            f"{100 * merged['success_rate']:.0f}% on the test layouts; wrote {out}/eval.json"
        )


def evaluate_large(trainer, config, carries, seeds, successes, num_episodes, capacity):
    """eval.json's fields of the 1000-layout test set (evaluation.TEST_1000) for every seed;
    `successes(carry, keys)` scores a carry's greedy policy."""
    import numpy as np

    from jaxswarm import evaluation
    from jaxswarm.baseline import evaluate_scripted

    keys = evaluation.layout_keys(evaluation.TEST_1000, num_episodes)
    rates = [float(np.mean(successes(c, keys))) for c in carries]
    mean, low, high = evaluation.success_interval(rates)
    scripted, _ = evaluate_scripted(trainer.env, config.env, keys=keys, capacity=capacity)
    return {
        "episodes_1000": num_episodes,
        "success_rate_1000": mean,
        "ci95_1000": [low, high],
        "per_seed_1000": dict(zip(map(str, seeds), rates, strict=True)),
        "scripted_success_rate_1000": scripted,
    }


# What a run is: a resumed run takes all of it from its config.json.
_RUN_DEFINING = ("algo", "method", "obstacles", "robots", "steps", "envs", "seeds", "seed",
                 "preset", "set", "failures")  # fmt: skip


def _refuse_flags_resume_cannot_honour(parser, args):
    """--resume continues the saved run exactly; a flag that would change it is refused."""
    given = [name for name in _RUN_DEFINING if getattr(args, name) != parser.get_default(name)]
    if given:
        flags = ", ".join("--" + name for name in given)
        raise UsageError(
            f"--resume continues the run in --out exactly as its config.json says; {flags} "
            "would change it (start a new --out instead)"
        )


def _make_writable_folder(out):
    why = files.why_not_writable(out)
    if why is not None:
        raise UsageError(f"--out {out!r} is not a writable folder: {why}")


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return USAGE_ERROR
    out = args.out or os.path.join("runs", datetime.datetime.now().strftime("%Y%m%d-%H%M%S"))
    try:
        if args.resume and not args.out:
            raise UsageError("--resume needs --out, the folder of the run to continue")
        if args.robots < 1:
            raise UsageError(f"--robots {args.robots} is out of range; allowed 1..16")
        if args.resume:
            _refuse_flags_resume_cannot_honour(parser, args)
        _make_writable_folder(out)
        try:  # before anything compiles, imports included
            args.compile_cache_state = compile_cache.start(args.compile_cache)
        except ValueError as error:
            raise UsageError(str(error)) from None
        if args.coordinator is not None:
            run_distributed(args, out)
        elif args.algo == "scripted":
            run_scripted(args, out)
        elif args.algo.startswith("brax-"):
            run_brax(args, out)
        else:
            run_training(args, out)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return USAGE_ERROR
    except NonFiniteLoss as error:
        print(f"error: {error}", file=sys.stderr)
        return NON_FINITE
    except KeyboardInterrupt:
        print(
            f"\ninterrupted; the last checkpoint is in {out}/checkpoints "
            f"(continue with --out {out} --resume)",
            file=sys.stderr,
        )
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
