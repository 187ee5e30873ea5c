"""Quasi-static motion of the robot aggregate and its contacts with the world.

The foot-bots push with up to 15 N against a payload whose ground friction is near 1.5 N, so
velocities settle within a couple of ticks; we solve for velocities instead of integrating forces.
Each tick the payload twist (vx, vy, omega) is the weighted least-squares fit to every attached
robot's wheel-commanded velocity at its grip point, rolling being cheap and sideways slip dear.
"""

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
    # The product with the adjugate written out: a batched 3x3 matmul vectorises poorly.
    x0 = c00 * b[0] + c01 * b[1] + c02 * b[2]
    x1 = c01 * b[0] + c11 * b[1] + c12 * b[2]
    x2 = c02 * b[0] + c12 * b[1] + c22 * b[2]
    return jnp.stack([x0, x1, x2]) / det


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
    # W_i = h h^T + k n n^T weighs robot i's grip-point velocity error; J_i = [I | p_i] maps the
    # twist to that velocity, p_i = perp(r_i). The normal equations sum J_i^T W_i J_i, whose
    # blocks are W_i, W_i p_i and p_i^T W_i p_i. Written out in scalars: as einsums over these
    # tiny matrices the batched step spent a third of its physics time in small matrix products.
    hx, hy = jnp.cos(heading), jnp.sin(heading)  # (N,) heading h; the normal n is (-hy, hx)
    weight = attached.astype(jnp.float32)
    w_xx = weight * (hx * hx + slip_weight * hy * hy)
    w_xy = weight * (hx * hy - slip_weight * hx * hy)
    w_yy = weight * (hy * hy + slip_weight * hx * hx)
    px, py = -grip_offset[:, 1], grip_offset[:, 0]
    wp_x, wp_y = w_xx * px + w_xy * py, w_xy * px + w_yy * py  # W_i p_i
    vx, vy = hx * forward_speed, hy * forward_speed  # commanded grip-point velocity
    wv_x, wv_y = w_xx * vx + w_xy * vy, w_xy * vx + w_yy * vy  # W_i v_i
    m_xx, m_xy, m_yy = jnp.sum(w_xx), jnp.sum(w_xy), jnp.sum(w_yy)
    m_xw, m_yw = jnp.sum(wp_x), jnp.sum(wp_y)
    m_ww = jnp.sum(px * wp_x + py * wp_y)
    normal_matrix = jnp.array([[m_xx, m_xy, m_xw], [m_xy, m_yy, m_yw], [m_xw, m_yw, m_ww]])
    rhs = jnp.array([jnp.sum(wv_x), jnp.sum(wv_y), jnp.sum(px * wv_x + py * wv_y)])
    scale = 1.0 + m_xx + m_yy + m_ww
    return _solve3(normal_matrix + TWIST_REGULARIZATION * scale * jnp.eye(3), rhs)


def grip_offsets(payload_angle, ring_angle):
    """(,) payload angle, (N,) ring angles in the payload frame -> (N, 2) world offsets.

    By the angle-sum identities: one sine and cosine per aggregate, not one per robot (the ring
    angles are constants, so theirs fold away), since the step computes these three times a tick.
    """
    c, s = jnp.cos(payload_angle), jnp.sin(payload_angle)
    ring_c, ring_s = jnp.cos(ring_angle), jnp.sin(ring_angle)
    return geo.RING_RADIUS * jnp.stack([c * ring_c - s * ring_s, s * ring_c + c * ring_s], -1)


def _penetrations(bodies, body_radius, body_active, obstacles):
    """Depth (B, M) and separating normals, x and y (B, M) each, of the aggregate's bodies.

    x and y stay in separate arrays so that vector units work along the contact axis.
    """
    cylinders, piece_lo, piece_hi, static_discs, static_active = obstacles
    bx, by = bodies[:, 0:1], bodies[:, 1:2]  # (B, 1)
    rb = body_radius[:, None]
    hx, hy = geo.ARENA_HALF_EXTENT[0], geo.ARENA_HALF_EXTENT[1]
    depths = [rb - (bx + hx), rb - (hx - bx), rb - (by + hy), rb - (hy - by)]
    one, zero = jnp.ones_like(bx), jnp.zeros_like(bx)
    normal_x = [one, -one, zero, zero]
    normal_y = [zero, zero, one, -one]

    def discs(centres, radius, active):
        qx, qy = bx - centres[None, :, 0], by - centres[None, :, 1]  # (B, M)
        dist = jnp.sqrt(qx * qx + qy * qy + 1e-12)
        depths.append((rb + radius - dist) * active[None])
        normal_x.append(qx / dist)
        normal_y.append(qy / dist)

    if cylinders.shape[0]:
        discs(cylinders, geo.CYLINDER_RADIUS, jnp.ones(cylinders.shape[0]))
    if static_discs is not None:
        discs(static_discs, geo.ROBOT_RADIUS, static_active)
    if piece_lo is not None:
        for k in range(piece_lo.shape[0]):
            # Distance to a box is the distance to its nearest point; empty boxes are skipped.
            cx = jnp.clip(bx, piece_lo[k, 0], piece_hi[k, 0])
            cy = jnp.clip(by, piece_lo[k, 1], piece_hi[k, 1])
            qx, qy = bx - cx, by - cy
            dist = jnp.sqrt(qx * qx + qy * qy + 1e-12)
            nonempty = jnp.all(piece_hi[k] > piece_lo[k])
            depths.append(jnp.where(nonempty, rb - dist, 0.0))
            normal_x.append(qx / dist)
            normal_y.append(qy / dist)
    depth = jnp.maximum(jnp.concatenate(depths, axis=1), 0.0) * body_active[:, None]
    return depth, jnp.concatenate(normal_x, axis=1), jnp.concatenate(normal_y, axis=1)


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

    shift = jnp.zeros(2)
    for _ in range(CONTACT_ITERATIONS):
        depth, normal_x, normal_y = _penetrations(
            bodies + shift, body_radius, body_active, obstacles
        )
        # The deepest contact by mask rather than argmax and gather, which vectorise poorly;
        # exact ties (rare) share their mean normal and the next iteration finishes the job.
        deepest = jnp.max(depth)
        is_deepest = (depth >= deepest).astype(depth.dtype)
        count = jnp.sum(is_deepest)
        normal = jnp.stack([jnp.sum(is_deepest * normal_x), jnp.sum(is_deepest * normal_y)])
        shift = shift + deepest * normal / count
    depth, _, _ = _penetrations(bodies + shift, body_radius, body_active, obstacles)
    return shift, jnp.max(depth)


def max_penetration(bodies, body_radius, body_active, obstacles):
    """Deepest overlap of the aggregate with the world, metres (0 when nothing overlaps)."""
    return jnp.max(_penetrations(bodies, body_radius, body_active, obstacles)[0])
