"""The coordination methods' policy inputs."""

import jax.numpy as jnp
import numpy as np

from jaxswarm import methods
from jaxswarm.envs import OBS_DIM, CollectiveTransport, TeamView
from jaxswarm.envs.transport import POSITION_SCALE


def _team(num_robots, attached=None):
    env = CollectiveTransport(num_robots=num_robots, obstacles="0")
    positions = jnp.stack([jnp.cos(env.ring_angle), jnp.sin(env.ring_angle)], axis=-1)
    attached = jnp.ones(num_robots, bool) if attached is None else attached
    vel = jnp.zeros((num_robots, 2))
    return TeamView(positions * POSITION_SCALE, vel, jnp.zeros(num_robots), attached)


def test_gk_slots_mean_the_same_neighbour_to_every_robot():
    num_robots = 5
    features = np.asarray(methods.gk_features(_team(num_robots)))
    assert features.shape == (num_robots, 4 * (num_robots - 1))
    slot_xy = features.reshape(num_robots, num_robots - 1, 4)[..., :2]
    own_angle = 2 * np.pi * np.arange(num_robots) / num_robots
    slot_angle = np.arctan2(slot_xy[..., 1], slot_xy[..., 0])
    # Slot k holds the robot k + 1 places counter-clockwise, whichever robot looks.
    offset = np.mod(slot_angle - own_angle[:, None], 2 * np.pi)
    expected = 2 * np.pi * np.arange(1, num_robots) / num_robots
    np.testing.assert_allclose(offset, np.broadcast_to(expected, offset.shape), atol=1e-5)


def test_gk_zeroes_a_failed_robot_and_sizes_the_input():
    attached = jnp.array([True, False, True, True])
    features = np.asarray(methods.gk_features(_team(4, attached))).reshape(4, 3, 4)
    # Robot 1 is slot 0 for robot 0, slot 2 for robot 2, slot 1 for robot 3.
    for robot, slot in ((0, 0), (2, 2), (3, 1)):
        np.testing.assert_array_equal(features[robot, slot], 0.0)
    np.testing.assert_allclose(features[0, 1, :2], [-1.0, 0.0], atol=1e-6)  # robot 2, opposite
    assert methods.input_dim("gk", 4) == OBS_DIM + 12
    assert methods.input_dim("gsp", 4) == OBS_DIM + 1 and methods.input_dim("ic", 4) == OBS_DIM
