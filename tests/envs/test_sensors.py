"""The ray cast's shortcut: which rays can meet another robot of the gripping ring."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.envs import CollectiveTransport, sensors


def _states(env, params, num_states):
    """Fresh episodes whose robots point every which way (each turns on its own)."""
    keys = jax.random.split(jax.random.key(0), num_states)
    _, states = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    shape = (num_states, env.num_robots)
    heading = jax.random.uniform(jax.random.key(1), shape, minval=-np.pi, maxval=np.pi)
    return states.replace(robot_heading=heading)


@functools.partial(jax.jit, static_argnames="see_robots")
def _cast(states, see_robots):
    cast = lambda s: sensors.ray_distances(
        s.robot_pos, s.robot_heading, s.layout, False, see_robots
    )  # noqa: E731
    return jax.vmap(cast)(states)


@pytest.mark.parametrize("num_robots", [2, 3, 4, 5, 6])
def test_neighbour_cone_bounds_the_rays_that_meet_a_gripping_robot(num_robots):
    # Over random headings, every ray that meets another robot (nearer with the robots than
    # without) points within neighbour_cone of the direction to the payload, and some point
    # within half a degree of it: the bound holds and is tight.
    env = CollectiveTransport(num_robots=num_robots, obstacles="0")
    states = _states(env, env.default_params, 3000)
    meets_robot = np.asarray(_cast(states, True) < _cast(states, False))
    ray_angle = np.asarray(states.robot_heading)[..., None] + np.asarray(sensors.RAY_ANGLES)
    to_payload = np.asarray(states.payload_pos)[:, None] - np.asarray(states.robot_pos)
    payload_angle = np.arctan2(to_payload[..., 1], to_payload[..., 0])[..., None]
    off = np.abs((ray_angle - payload_angle + np.pi) % (2 * np.pi) - np.pi)[meets_robot]
    cone = sensors.neighbour_cone(num_robots)
    assert off.size > 100
    assert off.max() <= cone + 1e-4
    assert off.max() >= cone - np.deg2rad(0.5)


@pytest.mark.parametrize("num_robots, half_angle_deg", [(4, 60), (5, 60), (3, 30), (4, 45)])
def test_readings_skip_the_robots_only_where_no_reading_changes(num_robots, half_angle_deg):
    # 4 robots at 60 degrees take the shortcut; 5 robots at 60 (cone 60.9), 3 at 30 (34.7)
    # and 4 at 45 (50.8) must not: some of their unmasked rays meet a neighbour.
    env = CollectiveTransport(num_robots=num_robots, obstacles="2")
    params = env.default_params.replace(payload_facing_half_angle=np.deg2rad(half_angle_deg))
    states = _states(env, params, 500)

    def every_robot_cast_at(s):
        distance = sensors.ray_distances(s.robot_pos, s.robot_heading, s.layout, False)
        value = sensors.reading(distance, params.proximity_range, params.proximity_model)
        facing = sensors.payload_facing(
            s.robot_pos, s.robot_heading, s.payload_pos, params.payload_facing_half_angle
        )
        return jnp.where(facing, 0.0, value)

    got = jax.jit(jax.vmap(env.readings, in_axes=(0, None)))(states, params)
    want = jax.jit(jax.vmap(every_robot_cast_at))(states)
    np.testing.assert_array_equal(got, want)
