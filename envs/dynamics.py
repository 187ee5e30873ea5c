"""Quasi-static motion of the robot aggregate and its contacts with the world.

The foot-bots push with up to 15 N against a payload whose ground friction is near 1.5 N, so velocities
settle within a couple of ticks; we solve for velocities directly instead of integrating forces.
Each tick the payload twist (vx, vy, omega) is the weighted least-squares fit to every attached robot's
wheel-commanded velocity at its grip point, rolling being cheap and sideways slip expensive.
"""

import jax
import jax.numpy as jnp

from jaxswarm.envs import geometry as geo

CONTACT_ITERATIONS = 4
CONTACT_TOLERANCE = 1e-5  # metres of residual overlap that count as touching, not penetrating
# Keeps the 3x3 system invertible when fewer than two robots grip (it acts as a faint ground drag).
TWIST_REGULARIZATION = 1e-6


def _solve3(a, b):
    """Solves the symmetric 3x3 system a x = b by the adjugate: (3, 3), (3,) -> (3,)."""
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    adjugate = jnp.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]])
    return adjugate @ b / det


def payload_twist(grip_offset, heading, forward_speed, attached, slip_weight):
    """Payload velocity that best agrees with the attached robots' wheels.

    Args:
      grip_offset: (N, 2) robot centres relative to the payload centre, world frame, metres.
      heading: (N,) robot headings, radians.
      forward_speed: (N,) wheel-commanded forward speeds, m/s.
      attached: (N,) bool, robots that grip the payload.
      slip_weight: sideways-to-rolling resistance ratio of a wheel (>= 1).

    Returns:
      (3,) twist: linear velocity (2,) in m/s and angular velocity in rad/s.
    """
    along = geo.unit(heading)  # (N, 2)
    across = jnp.stack([-along[:, 1], along[:, 0]], axis=-1)
    weight = attached.astype(jnp.float32)
    # W_i = h h^T + k n n^T; J_i maps the twist to the grip point's velocity: [I | perp(r_i)].
    w = (along[:, :, None] * along[:, None, :]) + slip_weight * (
        across[:, :, None] * across[:, None, :]
    )
    w = w * weight[:, None, None]
    perp = jnp.stack([-grip_offset[:, 1], grip_offset[:, 0]], axis=-1)  # (N, 2)
    jac = jnp.concatenate(
        [jnp.broadcast_to(jnp.eye(2), (heading.shape[0], 2, 2)), perp[:, :, None]], -1
    )
    normal_matrix = jnp.einsum("nki,nkl,nlj->ij", jac, w, jac)
    commanded = along * forward_speed[:, None]
    rhs = jnp.einsum("nki,nkl,nl->i", jac, w, commanded)
    scale = 1.0 + jnp.trace(normal_matrix)
    return _solve3(normal_matrix + TWIST_REGULARIZATION * scale * jnp.eye(3), rhs)


def grip_offsets(payload_angle, ring_angle):
    """(,) payload angle, (N,) ring angles in the payload frame -> (N, 2) world offsets."""
    return geo.RING_RADIUS * geo.unit(payload_angle + ring_angle)


def _penetrations(bodies, body_radius, body_active, obstacles):
    """Depth (B, M) and separating normals (B, M, 2) of every aggregate body against the world."""
    cylinders, cylinder_active, piece_lo, piece_hi, static_discs, static_active = obstacles
    wall_depth, wall_normal = geo.disc_arena_push(bodies, body_radius)
    wall_normal = jnp.broadcast_to(wall_normal, wall_depth.shape + (2,))

    def discs(centres, radius, active):
        depth, normal = geo.disc_disc_push(
            bodies[:, None], body_radius[:, None], centres[None], radius
        )
        return depth * active[None], normal

    cyl_depth, cyl_normal = discs(cylinders, geo.CYLINDER_RADIUS, cylinder_active)
    rob_depth, rob_normal = discs(static_discs, geo.ROBOT_RADIUS, static_active)
    box_depth, box_normal = geo.disc_box_push(
        bodies[:, None], body_radius[:, None], piece_lo[None], piece_hi[None]
    )
    depth = jnp.concatenate([wall_depth, cyl_depth, rob_depth, box_depth], axis=1)
    normal = jnp.concatenate([wall_normal, cyl_normal, rob_normal, box_normal], axis=1)
    return depth * body_active[:, None], normal


def resolve_contacts(bodies, body_radius, body_active, obstacles):
    """Translation that removes the aggregate's overlap with the world, sliding along it.

    Each iteration moves the rigid aggregate out of its deepest contact along that contact's normal,
    so the motion along the surface is kept: the aggregate slides. A few iterations settle corners.

    Args:
      bodies: (B, 2) centres of the payload and of the robots, after the tick's motion.
      body_radius: (B,) radii. body_active: (B,) float, 1 for bodies that belong to the aggregate.
      obstacles: tuple of world obstacles, see `_penetrations`.

    Returns:
      shift (2,) to add to every body, and the residual depth () after it.
    """

    def push(shift, _):
        depth, normal = _penetrations(bodies + shift, body_radius, body_active, obstacles)
        flat = jnp.argmax(depth)
        deepest = depth.reshape(-1)[flat]
        return shift + deepest * normal.reshape(-1, 2)[flat], None

    shift, _ = jax.lax.scan(push, jnp.zeros(2), None, length=CONTACT_ITERATIONS)
    depth, _ = _penetrations(bodies + shift, body_radius, body_active, obstacles)
    return shift, jnp.max(depth)


def max_penetration(bodies, body_radius, body_active, obstacles):
    """Deepest overlap of the aggregate with the world, metres (0 when nothing overlaps)."""
    depth, _ = _penetrations(bodies, body_radius, body_active, obstacles)
    return jnp.max(depth)
