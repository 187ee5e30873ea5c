"""Planar geometry shared by the dynamics and the sensors: rotations, ray casts, penetrations.

Every function here is written for single points, rays or discs and broadcasts over leading axes.
Divisions and square roots are guarded so that `jax.grad` stays finite where a branch is not taken.
"""

import jax.numpy as jnp

# Arena, payload and robot sizes (metres), SPEC section 1.
ARENA_HALF_EXTENT = jnp.array([9.85, 4.85])  # inner faces of the walls, |x| <= 9.85, |y| <= 4.85
PAYLOAD_RADIUS = 0.5
ROBOT_RADIUS = 0.085036758
RING_RADIUS = 0.6  # robot centres around the payload centre
WHEEL_BASE = 0.14
CYLINDER_RADIUS = 0.5
GATE_HALF_THICKNESS = 0.25
AGGREGATE_RADIUS = RING_RADIUS + ROBOT_RADIUS  # bounding disc of payload + gripping robots

_TINY = 1e-9
FAR = 1e6  # stands for "no hit" in ray casts


def unit(angle):
    """(...,) radians -> (..., 2) unit vectors."""
    return jnp.stack([jnp.cos(angle), jnp.sin(angle)], axis=-1)


def rotate(vec, angle):
    """Rotates (..., 2) vectors by (...,) radians."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.stack([c * vec[..., 0] - s * vec[..., 1], s * vec[..., 0] + c * vec[..., 1]], -1)


def wrap_angle(angle):
    """Maps radians into [-pi, pi)."""
    return (angle + jnp.pi) % (2 * jnp.pi) - jnp.pi


def safe_norm(vec):
    """Euclidean norm of (..., 2) vectors with a finite gradient at zero."""
    sq = jnp.sum(vec * vec, axis=-1)
    positive = sq > _TINY
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


def ray_disc(origin, direction, centre, radius):
    """Distance along a ray to a disc's boundary.

    Args:
      origin: (..., 2) ray origins.
      direction: (..., 2) unit directions.
      centre: (..., 2) disc centres (broadcast against the rays).
      radius: (...,) or scalar disc radii.

    Returns:
      (...,) distance to the first crossing; 0 when the origin is inside the disc; FAR on a miss.
    """
    rel = origin - centre
    b = jnp.sum(rel * direction, axis=-1)
    c = jnp.sum(rel * rel, axis=-1) - radius**2
    disc = b * b - c
    hits_line = disc > 0.0
    root = jnp.sqrt(jnp.where(hits_line, disc, 1.0))
    t = -b - root
    ahead = hits_line & (t >= 0.0)
    return jnp.where(c <= 0.0, 0.0, jnp.where(ahead, t, FAR))


def _safe_inverse(x):
    return 1.0 / jnp.where(jnp.abs(x) < _TINY, jnp.where(x < 0, -_TINY, _TINY), x)


def ray_box(origin, direction, lo, hi):
    """Distance along a ray to an axis-aligned box (slab method).

    Args:
      origin, direction: (..., 2).
      lo, hi: (..., 2) box corners, lo <= hi; a box with lo == hi on an axis is empty.

    Returns:
      (...,) distance to entry, 0 when the origin is inside, FAR on a miss or for an empty box.
    """
    inv = _safe_inverse(direction)
    t1 = (lo - origin) * inv
    t2 = (hi - origin) * inv
    t_enter = jnp.max(jnp.minimum(t1, t2), axis=-1)
    t_exit = jnp.min(jnp.maximum(t1, t2), axis=-1)
    nonempty = jnp.all(hi > lo, axis=-1)
    hit = nonempty & (t_exit >= jnp.maximum(t_enter, 0.0))
    return jnp.where(hit, jnp.maximum(t_enter, 0.0), FAR)


def ray_arena(origin, direction):
    """Distance along a ray from inside the arena to its walls: (..., 2) -> (...,)."""
    inv = _safe_inverse(direction)
    bound = jnp.where(direction > 0, ARENA_HALF_EXTENT, -ARENA_HALF_EXTENT)
    t = (bound - origin) * inv
    t = jnp.where(jnp.abs(direction) < _TINY, FAR, t)
    return jnp.maximum(jnp.min(t, axis=-1), 0.0)


def disc_disc_push(centre, radius, other, other_radius):
    """Penetration of a disc into another disc and the direction that separates them.

    Returns:
      depth (...,) >= 0, and normal (..., 2), the unit direction to move `centre` along.
    """
    rel = centre - other
    dist = safe_norm(rel)
    depth = jnp.maximum(radius + other_radius - dist, 0.0)
    normal = rel / jnp.maximum(dist, _TINY)[..., None]
    return depth, normal


def disc_box_push(centre, radius, lo, hi):
    """Penetration of a disc into an axis-aligned box; an empty box gives depth 0.

    The disc centre is assumed outside the box (true for the small steps of this task), so the
    closest point of the box gives the separating direction.
    """
    closest = jnp.clip(centre, lo, hi)
    rel = centre - closest
    dist = safe_norm(rel)
    nonempty = jnp.all(hi > lo, axis=-1)
    depth = jnp.where(nonempty, jnp.maximum(radius - dist, 0.0), 0.0)
    normal = rel / jnp.maximum(dist, _TINY)[..., None]
    return depth, normal


def disc_arena_push(centre, radius):
    """Penetration of discs into the four walls: (..., 2), (...,) -> depth (..., 4), normal (4, 2).

    Walls in the order -x, +x, -y, +y; each normal points back into the arena.
    """
    x, y = centre[..., 0], centre[..., 1]
    hx, hy = ARENA_HALF_EXTENT[0], ARENA_HALF_EXTENT[1]
    depth = jnp.stack(
        [radius - (x + hx), radius - (hx - x), radius - (y + hy), radius - (hy - y)], axis=-1
    )
    normal = jnp.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    return jnp.maximum(depth, 0.0), normal
