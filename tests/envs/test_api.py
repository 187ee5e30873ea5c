"""The environment's interface: shapes, dtypes, tracing, determinism, argument checks."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.envs import NUM_ACTIONS, OBS_DIM, CollectiveTransport, discrete_to_wheel_delta

NUM_ROBOTS = 4
NUM_ENVS = 8


@pytest.fixture(scope="module")
def env():
    return CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="2")


@pytest.fixture(scope="module")
def params(env):
    return env.default_params


@pytest.fixture(scope="module")
def fns(env):
    """Each function jitted once for the whole module; a second trace fails the test."""

    # Distinct functions: chex counts traces per function, and a bound method hashes the same.
    def step(key, state, action, params):
        return env.step(key, state, action, params)

    def batched_reset(key, params):
        return env.reset(key, params)

    def batched_step(key, state, action, params):
        return env.step(key, state, action, params)

    return {
        "step": jax.jit(chex.assert_max_traces(step, n=1)),
        "vreset": jax.jit(jax.vmap(chex.assert_max_traces(batched_reset, n=1), (0, None))),
        "vstep": jax.jit(jax.vmap(chex.assert_max_traces(batched_step, n=1), (0, 0, 0, None))),
    }


@pytest.fixture(scope="module")
def first_state(fns, params):
    _, states = fns["vreset"](jax.random.split(jax.random.key(0), NUM_ENVS), params)
    return jax.tree.map(lambda x: x[0], states)


def _check_step_output(out, batch=()):
    obs, state, reward, terminated, truncated, info = out
    chex.assert_shape(obs, (*batch, NUM_ROBOTS, OBS_DIM))
    chex.assert_type(obs, jnp.float32)
    chex.assert_shape(reward, (*batch, NUM_ROBOTS))
    chex.assert_type(reward, jnp.float32)
    for flag in (terminated, truncated):
        chex.assert_shape(flag, batch)
        assert flag.dtype == jnp.bool_
    chex.assert_shape(info.final_obs, (*batch, NUM_ROBOTS, OBS_DIM))
    chex.assert_type(info.final_obs, jnp.float32)
    chex.assert_shape(info.final_team.broadcast, (*batch, NUM_ROBOTS))
    chex.assert_shape(info.final_team.robot_vel, (*batch, NUM_ROBOTS, 2))
    chex.assert_shape(info.heading_change, batch)
    chex.assert_shape(info.attached, (*batch, NUM_ROBOTS))
    assert info.attached.dtype == jnp.bool_
    chex.assert_shape(info.payload_pos, (*batch, 2))
    _check_state(state, batch)


def _check_state(state, batch=()):
    n = NUM_ROBOTS
    shapes = {
        "payload_pos": ((2,), jnp.float32),
        "payload_angle": ((), jnp.float32),
        "robot_pos": ((n, 2), jnp.float32),
        "robot_heading": ((n,), jnp.float32),
        "wheel_speed": ((n, 2), jnp.float32),
        "fail_tick": ((n,), jnp.int32),
        "time": ((), jnp.int32),
    }
    for name, (shape, dtype) in shapes.items():
        leaf = getattr(state, name)
        chex.assert_shape(leaf, (*batch, *shape))
        assert leaf.dtype == dtype, name
    chex.assert_shape(state.layout.cylinders, (*batch, 2, 2))
    chex.assert_shape([state.layout.gate_lo, state.layout.gate_hi], (*batch, 2, 2))


def test_step_shapes_dtypes_under_jit_trace_once(fns, params, first_state):
    state = first_state
    key = jax.random.key(1)
    for _ in range(4):
        key, step_key = jax.random.split(key)
        action = jnp.full((NUM_ROBOTS, 2), 0.05, jnp.float32)
        out = fns["step"](step_key, state, action, params)
        _check_step_output(out)
        state = out[1]
    assert int(state.time) == 4


def test_reset_and_step_under_vmap(fns, params):
    keys = jax.random.split(jax.random.key(2), NUM_ENVS)
    obs, states = fns["vreset"](keys, params)
    chex.assert_shape(obs, (NUM_ENVS, NUM_ROBOTS, OBS_DIM))
    chex.assert_type(obs, jnp.float32)
    _check_state(states, (NUM_ENVS,))
    actions = jnp.zeros((NUM_ENVS, NUM_ROBOTS, 2))
    for _ in range(3):
        out = fns["vstep"](keys, states, actions, params)
        _check_step_output(out, (NUM_ENVS,))
        states = out[1]
    chex.assert_tree_all_finite(out[:3])


def _episode(fns, params, key, num_ticks=12):
    """The layouts and a short batched episode from one key."""
    key_reset, key_run = jax.random.split(key)
    obs, states = fns["vreset"](jax.random.split(key_reset, NUM_ENVS), params)
    trace = [(obs, states)]
    action = jnp.broadcast_to(jnp.array([0.1, 0.05]), (NUM_ENVS, NUM_ROBOTS, 2))
    for step_key in jax.random.split(key_run, num_ticks):
        out = fns["vstep"](jax.random.split(step_key, NUM_ENVS), states, action, params)
        states = out[1]
        trace.append(out)
    return trace


def test_same_key_same_episode_different_keys_different_layouts(fns, params):
    first = _episode(fns, params, jax.random.key(7))
    again = _episode(fns, params, jax.random.key(7))
    chex.assert_trees_all_equal(first, again)  # bit-identical
    other = _episode(fns, params, jax.random.key(8))
    start, other_start = first[0][1], other[0][1]
    assert not np.allclose(start.payload_pos, other_start.payload_pos)
    assert not np.allclose(start.layout.cylinders, other_start.layout.cylinders)
    # Within one batch, each environment has its own layout.
    assert len(np.unique(np.asarray(start.payload_pos[:, 0]))) == NUM_ENVS


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"num_robots": 0}, "num_robots"),
        ({"num_robots": 2.5}, "num_robots"),
        ({"obstacles": "3"}, "obstacles"),
    ],
)
def test_invalid_constructor_arguments(kwargs, field):
    with pytest.raises(ValueError, match=field):
        CollectiveTransport(**kwargs)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"dt": -1.0}, "dt"),
        ({"reward": "foo"}, "reward"),
        ({"proximity_model": "cubic"}, "proximity_model"),
        ({"proximity_reduction": "max"}, "proximity_reduction"),
        ({"observed_proximity": "argos"}, "observed_proximity"),
        ({"max_steps": 0}, "max_steps"),
        ({"max_wheel_delta": 0.0}, "max_wheel_delta"),
        ({"slip_weight": 0.5}, "slip_weight"),
        ({"gate_opening": 1.0}, "gate_opening"),
        ({"failure_probability": 1.5}, "failure_probability"),
        ({"goal": (30.0, 0.0)}, "goal"),
    ],
)
def test_bad_params_raise_naming_the_field(env, params, change, field):
    with pytest.raises(ValueError, match=field):
        env.check_params(params.replace(**change))


def test_default_params_pass_the_check(env, params):
    assert env.check_params(params) is params


def test_non_finite_actions_count_as_no_change(fns, params, first_state):
    """Documented: a NaN/inf entry of an action is a zero wheel change."""
    state = first_state.replace(wheel_speed=jnp.full((NUM_ROBOTS, 2), 3.0, jnp.float32))
    action = jnp.array(
        [[jnp.nan, 0.05], [jnp.inf, -jnp.inf], [0.0, jnp.nan], [-0.05, 0.05]], jnp.float32
    )
    obs, next_state, reward, _, _, info = fns["step"](jax.random.key(3), state, action, params)
    chex.assert_tree_all_finite((obs, next_state, reward, info))
    expected = 3.0 + np.array([[0.0, 0.05], [0.0, 0.0], [0.0, 0.0], [-0.05, 0.05]])
    np.testing.assert_allclose(np.asarray(next_state.wheel_speed), expected, atol=1e-6)


def test_discrete_actions_cover_every_pair():
    delta = 0.1
    pairs = np.asarray(discrete_to_wheel_delta(jnp.arange(NUM_ACTIONS), delta))
    assert pairs.shape == (NUM_ACTIONS, 2)
    got = {tuple(np.round(p / delta).astype(int)) for p in pairs}
    assert got == {(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)}
    np.testing.assert_allclose(np.abs(pairs[pairs != 0]), delta, rtol=1e-6)
    # Batched actions keep their leading axes.
    assert discrete_to_wheel_delta(jnp.zeros((5, 4), jnp.int32), delta).shape == (5, 4, 2)


def test_observed_proximity_linear_changes_only_the_observed_rays(env, params):
    """The policy sees 1 - d / range for each ray; the reward keeps the sensor's readings."""
    linear = params.replace(observed_proximity="linear")
    keys = jax.random.split(jax.random.key(3), 3)
    step = jax.jit(env.step, static_argnums=3)
    action = jnp.full((NUM_ROBOTS, 2), 0.05)
    _, state = env.reset(keys[0], params)
    sensor_out = step(keys[1], state, action, params)
    linear_out = step(keys[1], state, action, linear)
    np.testing.assert_array_equal(sensor_out[2], linear_out[2])  # rewards
    sensed, seen = np.asarray(sensor_out[0][..., 7:]), np.asarray(linear_out[0][..., 7:])
    np.testing.assert_array_equal(sensor_out[0][..., :7], linear_out[0][..., :7])
    # The ARGoS reading r = a / (d + b) inverted: d, then what the linear encoding shows.
    hit = (sensed > 0.0) & (sensed < 1.0)
    assert hit.sum() >= 2, "the layout should put something within range of some rays"
    distance = 0.0100527 / sensed[hit] - 0.000163144
    np.testing.assert_allclose(seen[hit], 1.0 - distance / params.proximity_range, atol=1e-4)
    np.testing.assert_array_equal(seen[sensed == 0.0], 0.0)  # masked or out of range
    assert seen[hit].mean() > 2 * sensed[hit].mean()
