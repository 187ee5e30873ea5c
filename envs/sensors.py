"""The foot-bot's 24 proximity rays.

Each ray starts on the robot's body surface at 7.5 + 15 k degrees from its heading and reports the
nearest of walls, cylinders, gate pieces and other robots (gripping or failed).
"""

import jax.numpy as jnp
import numpy as np

from jaxswarm.envs import geometry as geo

NUM_RAYS = 24
RAY_ANGLES = jnp.deg2rad(7.5 + 15.0 * jnp.arange(NUM_RAYS))  # (24,) robot frame
_RAY_COS, _RAY_SIN = jnp.cos(RAY_ANGLES), jnp.sin(RAY_ANGLES)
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


def neighbour_cone(num_robots: int) -> float:
    """Radians: the widest angle from the direction to the payload's centre at which a ray of
    a robot gripping an evenly spaced ring can still meet another gripping robot (0 alone).

    A ray's line passes through its robot's centre, so it meets a disc of radius r at distance
    d when it points within asin(r / d) of the disc's centre. The nearest neighbour on a ring
    of radius R lies pi/2 - pi/N from the direction to the payload (the angle between a chord
    of the ring and its radius), d = 2 R sin(pi/N) away; farther ones lie nearer that
    direction. 50.8 degrees for 4 robots, 61 for 5: with 4 or fewer every such ray is one
    that `payload_facing` zeroes at its default 60 degrees.
    """
    if num_robots < 2:
        return 0.0
    step = np.pi / num_robots
    gap = 2 * float(geo.RING_RADIUS) * np.sin(step)
    return float(np.pi / 2 - step + np.arcsin(float(geo.ROBOT_RADIUS) / gap))


def ray_distances(robot_pos, robot_heading, layout, has_gate=True, see_robots=True):
    """Distance along each robot's rays to the nearest wall, obstacle or other robot, metres.

    The payload is left out on purpose: a ray more than 56.4 deg from the direction to the
    payload passes it by (its centre lies 0.6 |sin(angle)| > 0.5 m from the ray's line), and
    every ray within 60 deg is zeroed anyway (`payload_facing`). Components are kept in separate
    arrays so that the innermost axis is a long one for the vector units, not a pair (x, y).

    Args:
      robot_pos: (N, 2) centres of every robot (gripping or failed); robot i never sees itself.
      robot_heading: (N,) radians.
      layout: the episode's `Layout`.
      has_gate: static; False skips the gate's pieces.
      see_robots: static; False skips the other robots (for rays that `neighbour_cone` shows
        cannot meet them).

    Returns:
      (N, 24) distances from the body surface (geo.FAR when nothing is hit).
    """
    dx, dy = ray_directions(robot_heading)
    px, py = robot_pos[:, 0:1], robot_pos[:, 1:2]  # (N, 1)
    r = geo.ROBOT_RADIUS

    def to_disc(cx, cy, radius):
        qx, qy = px - cx, py - cy  # (N, 1): robot centre relative to disc centre
        # With the ray origin o = p + r d: b = d.(o - c) = s + r, |o - c|^2 = |q|^2 + 2 r s + r^2.
        s = dx * qx + dy * qy  # (N, 24)
        b = s + r
        c = (qx * qx + qy * qy) + 2 * r * s + (r * r - radius * radius)
        disc = b * b - c
        # The where keeps the gradient finite on a miss (sqrt' is infinite at 0).
        t = -b - jnp.sqrt(jnp.where(disc > 0.0, disc, 1.0))
        return jnp.where(c <= 0.0, 0.0, jnp.where((disc > 0.0) & (t >= 0.0), t, geo.FAR))

    # One disc at a time, folded into a running minimum: a min over a disc axis would make XLA
    # write every (robot, ray, disc) distance to memory before reducing them, the step's largest
    # array by far; elementwise minima fuse into one loop. The minimum is exact in any order.
    # Robot i's k-th neighbour is robot i + k (mod N): N - 1 rolls visit every other robot
    # once and never robot i itself, so no self-mask is needed.
    nearest = jnp.full(dx.shape, geo.FAR)
    for k in range(1, robot_pos.shape[0] if see_robots else 1):
        other = jnp.roll(robot_pos, -k, axis=0)
        hit = to_disc(other[:, 0:1], other[:, 1:2], geo.ROBOT_RADIUS)
        nearest = jnp.minimum(nearest, hit)
    for k in range(layout.cylinders.shape[0]):
        centre = layout.cylinders[k]
        nearest = jnp.minimum(nearest, to_disc(centre[0], centre[1], geo.CYLINDER_RADIUS))
    ox, oy = px + r * dx, py + r * dy
    hx, hy = geo.ARENA_HALF_EXTENT[0], geo.ARENA_HALF_EXTENT[1]
    ax, ay = jnp.maximum(jnp.abs(dx), 1e-9), jnp.maximum(jnp.abs(dy), 1e-9)
    to_walls = jnp.minimum((hx - jnp.sign(dx) * ox) / ax, (hy - jnp.sign(dy) * oy) / ay)
    nearest = jnp.minimum(nearest, jnp.maximum(to_walls, 0.0))
    if has_gate:
        origin = jnp.stack([ox, oy], axis=-1)[:, :, None]
        direction = jnp.stack([dx, dy], axis=-1)[:, :, None]
        to_gate = geo.ray_box(
            origin, direction, layout.gate_lo[None, None], layout.gate_hi[None, None]
        )
        nearest = jnp.minimum(nearest, jnp.min(to_gate, axis=-1))
    return nearest


def ray_directions(robot_heading):
    """(N,) headings -> x and y components (N, 24) of the world-frame ray directions.

    By the angle-sum identities, with one sine and cosine per robot instead of one per ray.
    """
    c, s = jnp.cos(robot_heading)[:, None], jnp.sin(robot_heading)[:, None]
    ca, sa = _RAY_COS[None], _RAY_SIN[None]
    return c * ca - s * sa, s * ca + c * sa


def payload_facing(robot_pos, robot_heading, payload_pos, half_angle):
    """(N, 24) bool: rays within `half_angle` radians of the direction to the payload.

    These rays always see the payload or a neighbour, so they carry no news; the authors zero them.
    Compared by cosines in the robot's frame (d . u >= cos(half_angle) |u|, with d the ray's
    constant direction there), which needs no arctangent and no world-frame ray directions.
    """
    to_payload = payload_pos - robot_pos  # (N, 2)
    local = geo.rotate(to_payload, -robot_heading)  # (N, 2), robot frame
    along = _RAY_COS[None] * local[:, 0:1] + _RAY_SIN[None] * local[:, 1:2]
    return along >= jnp.cos(half_angle) * geo.norm(to_payload)[:, None]
