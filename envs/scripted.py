"""A non-learning baseline that reads only a robot's own observation: face the goal, then drive."""

import jax.numpy as jnp

from jaxswarm.envs.transport import WHEEL_SCALE


def scripted_action(obs, max_wheel_delta, max_wheel_speed=10.0, turn_gain=20.0):
    """Wheel changes that steer each robot towards the goal.

    Every robot turns its own body towards the goal and drives forward once it roughly faces it,
    slowing down the more it must still turn. With every robot doing so the aggregate heads for
    the goal; it does not look at its proximity sensors, so it slides along obstacles it meets.

    Args:
      obs: (N, 31) observations (robot frame; see `CollectiveTransport`).
      max_wheel_delta: the environment's wheel change bound, cm/s per tick.

    Returns:
      (N, 2) wheel changes, cm/s.
    """
    to_goal = obs[:, 0:2]
    wheels = obs[:, 5:7] * WHEEL_SCALE
    bearing = jnp.arctan2(to_goal[:, 1], to_goal[:, 0])
    forward = max_wheel_speed * jnp.clip(jnp.cos(bearing), 0.0, 1.0) ** 4
    turn = jnp.clip(turn_gain * bearing, -max_wheel_speed, max_wheel_speed)
    target = jnp.stack([forward - turn, forward + turn], axis=-1)
    target = jnp.clip(target, -max_wheel_speed, max_wheel_speed)
    return jnp.clip(target - wheels, -max_wheel_delta, max_wheel_delta)
