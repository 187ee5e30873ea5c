"""Planar geometry shared by the dynamics and the sensors: sizes, rotations, the gate's ray cast.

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


def squared_norm(vec):
    """(..., 2) -> (...,) squared lengths, by components.

    Not `jnp.sum` over the pair axis: batched over environments, XLA on the CPU turns each such
    reduction into a kernel of its own that writes its result (and any broadcast of it) to memory,
    where the components fuse into the loop that reads them.
    """
    return vec[..., 0] * vec[..., 0] + vec[..., 1] * vec[..., 1]


def norm(vec):
    """(..., 2) -> (...,) Euclidean lengths (see `squared_norm`)."""
    return jnp.sqrt(squared_norm(vec))


def safe_norm(vec):
    """Euclidean norm of (..., 2) vectors with a finite gradient at zero."""
    sq = squared_norm(vec)
    positive = sq > _TINY
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, sq, 1.0)), 0.0)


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
