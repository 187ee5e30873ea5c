"""Robot failures (resilience study): how many fail, when, and what a failed robot does."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.envs import CollectiveTransport, layouts
from jaxswarm.envs.scripted import scripted_action

NUM_ROBOTS = 8
NUM_RESETS = 4000
MAX_FAILING = 6  # floor(0.75 * 8)


@pytest.fixture(scope="module")
def env():
    return CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="2")


@pytest.fixture(scope="module")
def fail_ticks(env):
    """(NUM_RESETS, N) failure ticks with failures on, and with them off (same keys)."""
    run = jax.jit(jax.vmap(lambda key, params: env.reset(key, params)[1].fail_tick, (0, None)))
    keys = jax.random.split(jax.random.key(0), NUM_RESETS)
    on = np.asarray(run(keys, env.default_params.replace(failures=True)))
    off = np.asarray(run(keys, env.default_params.replace(failures=False)))
    return on, off


def _capped_binomial(n, p, cap):
    """Probabilities of min(Binomial(n, p), cap) = 0..cap."""
    pmf = [math.comb(n, k) * p**k * (1 - p) ** (n - k) for k in range(n + 1)]
    return np.array(pmf[:cap] + [sum(pmf[cap:])])


def test_failure_counts_are_the_papers_capped_binomial(fail_ticks):
    # "each robot a 25% chance of failure up to the desired 75% of robot failures"
    on, off = fail_ticks
    count = np.sum(on != layouts.NEVER, axis=1)
    assert count.max() <= MAX_FAILING
    expected = _capped_binomial(NUM_ROBOTS, 0.25, MAX_FAILING)  # mean 2.0
    mean = expected @ np.arange(MAX_FAILING + 1)
    sd = np.sqrt(expected @ (np.arange(MAX_FAILING + 1) - mean) ** 2)
    assert abs(count.mean() - mean) < 5 * sd / np.sqrt(NUM_RESETS), count.mean()
    assert count.max() >= 5  # the tail is reached
    assert np.all(off == layouts.NEVER)
    assert np.all(np.any(on != layouts.NEVER, axis=0))  # every robot can fail


def test_failure_cap_keeps_a_random_subset():
    # With a 90% chance each, 8 robots nearly always draw more than 6: the cap binds.
    keys = jax.random.split(jax.random.key(1), 2000)
    draw = jax.vmap(lambda k: layouts.sample_failure_ticks(k, NUM_ROBOTS, 0.9, 0.75, 2250))
    failed = np.asarray(draw(keys)) != layouts.NEVER
    count = failed.sum(axis=1)
    assert count.max() == MAX_FAILING
    assert np.mean(count == MAX_FAILING) > 0.9
    # Which robots survive the cap is random: each robot fails in about 0.9 * (6/8 share).
    share = failed.mean(axis=0)
    assert np.all(np.abs(share - share.mean()) < 0.05), share


def test_failure_ticks_uniform_on_their_range(fail_ticks):
    on, _ = fail_ticks
    ticks = on[on != layouts.NEVER]
    assert ticks.min() >= 0 and ticks.max() <= 2250
    # Uniform on {0..2250}: mean 1125, standard deviation 650; 5 standard errors.
    assert abs(ticks.mean() - 1125) < 5 * 650 / np.sqrt(len(ticks)), ticks.mean()
    histogram, _ = np.histogram(ticks, bins=5, range=(0, 2251))
    expected = len(ticks) / 5
    assert np.all(np.abs(histogram - expected) < 5 * np.sqrt(expected)), histogram
    assert ticks.min() < 50 and ticks.max() > 2200


def test_failed_robot_stops_stays_and_is_silent(env):
    params = env.default_params.replace(max_wheel_delta=1.0)

    @jax.jit
    def tick(key, obs, state):
        # Spin and drive: every gripping robot's wheels are busy.
        action = scripted_action(obs, params.max_wheel_delta) + jnp.array([0.5, -0.5])
        return env.step(key, state, action, params)

    obs, state = jax.jit(env.reset)(jax.random.key(3), params)
    fail_tick = np.full(NUM_ROBOTS, layouts.NEVER, np.int32)
    fail_tick[2], fail_tick[5] = 10, 25
    state = state.replace(fail_tick=jnp.asarray(fail_tick))
    positions, wheels, broadcast, attached, readings = [], [], [], [], []
    for k in range(40):
        obs, state, _, terminated, truncated, info = tick(jax.random.key(k), obs, state)
        assert not bool(terminated | truncated)
        positions.append(np.asarray(state.robot_pos))
        wheels.append(np.asarray(state.wheel_speed))
        broadcast.append(np.asarray(info.final_team.broadcast))
        attached.append(np.asarray(info.attached))
        readings.append(np.asarray(info.final_obs)[:, 7:])
    positions, wheels, broadcast = np.stack(positions), np.stack(wheels), np.stack(broadcast)
    attached, readings = np.stack(attached), np.stack(readings)
    ticks = np.arange(40)  # step k starts at state.time == k
    for robot, fails_at in ((2, 10), (5, 25)):
        after = ticks >= fails_at
        assert np.all(attached[after, robot] == 0) and np.all(attached[~after, robot])
        assert np.all(wheels[after, robot] == 0.0)
        assert np.any(wheels[~after, robot] != 0.0)
        assert np.all(positions[after, robot] == positions[fails_at, robot])
        assert np.all(broadcast[after, robot] == 0.0)
        assert np.all(readings[after, robot] == 0.0)
        # Before it failed it moved with the payload.
        assert np.linalg.norm(positions[fails_at - 1, robot] - positions[0, robot]) > 1e-3
    # The others keep gripping, driving and moving.
    others = [0, 1, 3, 4, 6, 7]
    assert np.all(attached[:, others])
    assert np.linalg.norm(positions[-1, others] - positions[25, others], axis=-1).min() > 1e-3
    assert np.any(broadcast[:, others] > 0.0)
