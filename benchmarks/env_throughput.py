"""Steady-state environment throughput: a scanned random-action rollout, compile time apart.

    python -m benchmarks.env_throughput [--batches 1 64 1024 4096] [--ticks 200] [--compare]
    python -m benchmarks.env_throughput --physics mjx --batches 1 64 256   # MuJoCo MJX physics

One JSON object per batch size (env_steps_per_s counts environment ticks, robot_steps_per_s
robot ticks), stepping through `envs.batch.step` with one key per environment;
vmap_step_env_steps_per_s is the same rollout through `jax.vmap(env.step)` (--skip-vmap leaves it
out). With --compare
(needs the [compare] extra) VMAS's "transport" scenario runs at the
same batch sizes in the same process and the ratio is printed.
"""

import argparse
import time

import jax
import jax.numpy as jnp

from benchmarks.common import emit, environment_record
from jaxswarm.envs import PHYSICS, batch, make_transport


def make_rollout(env, params, num_envs, num_ticks, stepper="batch"):
    """A jitted key -> scalar rollout through the public API, with one key per environment.

    stepper "batch" is `envs.batch.step` (new episodes drawn only where one ended); "vmap" is
    `jax.vmap(env.step)`, which draws one for every environment on every tick.
    """
    if stepper == "batch":

        def step(keys, state, action):
            return batch.step(env, keys, state, action, params)
    else:
        step = jax.vmap(lambda k, s, a: env.step(k, s, a, params))

    def rollout(key):
        key_reset, key_clock, key_run = jax.random.split(key, 3)
        obs, state = batch.reset(env, jax.random.split(key_reset, num_envs), params)
        # Clocks spread over the episode, as in a long rollout: about B / max_steps episodes
        # end on each tick, instead of none until all end together.
        clock = jax.random.randint(key_clock, (num_envs,), 0, params.max_steps)
        state = state.replace(time=clock.astype(state.time.dtype))

        def tick(carry, key):
            state, total, endings = carry
            key_act, key_step = jax.random.split(key)
            action = jax.random.uniform(
                key_act,
                (num_envs, env.num_robots, 2),
                minval=-params.max_wheel_delta,
                maxval=params.max_wheel_delta,
            )
            obs, state, reward, terminated, truncated, _ = step(
                jax.random.split(key_step, num_envs), state, action
            )
            total = total + jnp.sum(reward) + jnp.sum(obs[..., -1])
            return (state, total, endings + jnp.sum(terminated | truncated)), None

        start = (state, jnp.zeros(()), jnp.zeros((), jnp.int32))
        (state, total, endings), _ = jax.lax.scan(tick, start, jax.random.split(key_run, num_ticks))
        return total, endings

    return jax.jit(rollout)


def measure(fn, key, repeats=3):
    """-> (compile seconds, steady seconds: the best of `repeats`, the last run's output)."""
    start = time.perf_counter()
    jax.block_until_ready(fn(key))
    first = time.perf_counter() - start
    best = float("inf")
    for i in range(repeats):
        start = time.perf_counter()
        out = jax.block_until_ready(fn(jax.random.fold_in(key, i + 1)))
        best = min(best, time.perf_counter() - start)
    return first - best, best, out


def vmas_rate(num_envs, num_ticks):
    import torch
    import vmas

    env = vmas.make_env(
        "transport", num_envs=num_envs, device="cpu", continuous_actions=True, n_agents=4, seed=0
    )
    env.reset()
    actions = [torch.zeros((num_envs, 2)) for _ in range(4)]
    for _ in range(5):
        env.step(actions)
    start = time.perf_counter()
    for _ in range(num_ticks):
        env.step([torch.rand((num_envs, 2)) * 2 - 1 for _ in range(4)])
    return num_envs * num_ticks / (time.perf_counter() - start)


def profile(env, params, num_envs, repeats=5):
    """Where a batched step's time goes: its parts timed alone, ms per batch (steady state)."""
    keys = jax.random.split(jax.random.key(0), num_envs)
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    action = jnp.full((num_envs, env.num_robots, 2), 0.5 * params.max_wheel_delta)
    parts = {
        "sample_reset_layout": lambda: jax.vmap(env._initial_state, in_axes=(0, None))(
            keys, params
        ),
        "observe_sensors": lambda: jax.vmap(env._observe, in_axes=(0, None))(state, params),
        "move_and_contacts": lambda: jax.vmap(env._move, in_axes=(0, 0, None))(
            state, action, params
        ),
        "step_with_auto_reset": lambda: jax.vmap(env.step, in_axes=(0, 0, 0, None))(
            keys, state, action, params
        ),
        "batch_step": lambda: batch.step(env, keys, state, action, params),
    }
    timings = {}
    for name, fn in parts.items():
        fn = jax.jit(fn)
        jax.block_until_ready(fn())
        start = time.perf_counter()
        for _ in range(repeats):
            jax.block_until_ready(fn())
        timings[name + "_ms"] = (time.perf_counter() - start) / repeats * 1e3
    return timings


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--ticks", type=int, default=200)
    parser.add_argument("--robots", type=int, default=4)
    parser.add_argument("--obstacles", default="2")
    parser.add_argument("--compare", action="store_true")
    parser.add_argument("--out", default=None, help="append JSON lines to this file")
    parser.add_argument("--profile", action="store_true", help="also time the step's parts")
    parser.add_argument("--physics", default="planar", choices=PHYSICS)
    parser.add_argument(
        "--skip-vmap", action="store_true", help="leave out the jax.vmap(env.step) rollout"
    )
    args = parser.parse_args(argv)
    env = make_transport(args.robots, args.obstacles, args.physics)
    params = env.default_params
    base = environment_record()
    for num_envs in args.batches:
        ticks = args.ticks if num_envs > 1 else max(args.ticks, 2000)
        fn = make_rollout(env, params, num_envs, ticks)
        key = jax.random.key(0)
        compile_s, run_s, (_, endings) = measure(fn, key)
        rate = num_envs * ticks / run_s
        record = {
            "benchmark": "env_throughput",
            "batch": num_envs,
            "ticks": ticks,
            "num_robots": args.robots,
            "obstacles": args.obstacles,
            "sensors": True,
            "physics": args.physics,
            "stepper": "envs.batch.step",
            "env_steps_per_s": rate,
            "robot_steps_per_s": rate * args.robots,
            "compile_s": compile_s,
            "steady_s": run_s,
            "episodes_ended_per_tick": int(endings) / ticks,
            **base,
        }
        if not args.skip_vmap:
            vmap_fn = make_rollout(env, params, num_envs, ticks, "vmap")
            vmap_s = measure(vmap_fn, key)[1]
            record["vmap_step_env_steps_per_s"] = num_envs * ticks / vmap_s
        if args.profile:
            record["profile"] = profile(env, params, num_envs)
        if args.compare:
            record["vmas_transport_env_steps_per_s"] = vmas_rate(num_envs, min(ticks, 100))
            record["ratio_vs_vmas"] = rate / record["vmas_transport_env_steps_per_s"]
        emit(record, args.out)


if __name__ == "__main__":
    main()
