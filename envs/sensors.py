"""The foot-bot's 24 proximity rays.

Each ray starts on the robot's body surface at 7.5 + 15 k degrees from its heading and reports the
nearest of walls, cylinders, gate pieces, other robots (gripping or failed) and the payload.
"""

import jax.numpy as jnp

from jaxswarm.envs import geometry as geo

NUM_RAYS = 24
RAY_ANGLES = jnp.deg2rad(7.5 + 15.0 * jnp.arange(NUM_RAYS))  # (24,) robot frame
PROXIMITY_MODELS = ("argos", "linear")

# ARGoS foot-bot proximity response to a distance d (m) from the body surface.
_ARGOS_CONTACT = 0.009889556
_ARGOS_NUMERATOR = 0.0100527
_ARGOS_OFFSET = 0.000163144


def reading(distance, proximity_range, model):
    """Distance (metres from the body surface) -> reading in [0, 1]; 0 beyond range."""
    if model == "argos":
        value = jnp.where(
            distance < _ARGOS_CONTACT,
            1.0,
            _ARGOS_NUMERATOR / (jnp.maximum(distance, _ARGOS_CONTACT) + _ARGOS_OFFSET),
        )
    elif model == "linear":
        value = 1.0 - distance / proximity_range
    else:
        raise ValueError(f"proximity model {model!r} not in {PROXIMITY_MODELS}")
    return jnp.where(distance <= proximity_range, jnp.clip(value, 0.0, 1.0), 0.0)


def ray_distances(robot_pos, robot_heading, payload_pos, layout, discs, disc_radius):
    """Distance along each robot's rays to the nearest thing, metres.

    Args:
      robot_pos: (N, 2) centres of every robot (attached or failed).
      robot_heading: (N,) radians.
      payload_pos: (2,) payload centre.
      layout: the episode's `Layout`.
      discs: (N, 2) robot centres that rays can hit; robot i never hits disc i.
      disc_radius: (N,) radii (0 disables a disc).

    Returns:
      (N, 24) distances from the body surface (FAR when nothing is hit in the arena).
    """
    angle = robot_heading[:, None] + RAY_ANGLES[None]  # (N, 24)
    direction = geo.unit(angle)  # (N, 24, 2)
    origin = robot_pos[:, None] + geo.ROBOT_RADIUS * direction

    num_robots = robot_pos.shape[0]
    not_self = ~jnp.eye(num_robots, dtype=bool)  # (N, N)
    to_robots = geo.ray_disc(
        origin[:, :, None], direction[:, :, None], discs[None, None], disc_radius[None, None]
    )  # (N, 24, N)
    to_robots = jnp.where(not_self[:, None, :] & (disc_radius > 0)[None, None], to_robots, geo.FAR)
    nearest = jnp.min(to_robots, axis=-1)
    nearest = jnp.minimum(nearest, geo.ray_disc(origin, direction, payload_pos, geo.PAYLOAD_RADIUS))
    nearest = jnp.minimum(nearest, geo.ray_arena(origin, direction))
    if layout.cylinders.shape[0]:
        to_cylinders = geo.ray_disc(
            origin[:, :, None], direction[:, :, None], layout.cylinders[None, None],
            geo.CYLINDER_RADIUS,
        )
        nearest = jnp.minimum(nearest, jnp.min(to_cylinders, axis=-1))
    to_gate = geo.ray_box(
        origin[:, :, None], direction[:, :, None], layout.gate_lo[None, None],
        layout.gate_hi[None, None],
    )
    return jnp.minimum(nearest, jnp.min(to_gate, axis=-1))


def payload_facing(robot_pos, robot_heading, payload_pos, half_angle):
    """(N, 24) bool: rays within `half_angle` radians of the direction to the payload.

    These rays always see the payload or a neighbour, so they carry no news; the authors zero them.
    """
    to_payload = payload_pos - robot_pos
    bearing = jnp.arctan2(to_payload[:, 1], to_payload[:, 0])
    relative = geo.wrap_angle(robot_heading[:, None] + RAY_ANGLES[None] - bearing[:, None])
    return jnp.abs(relative) <= half_angle
