"""A slow, independent float64 NumPy reference of the collective-transport step (SPEC section 1).

Written from the SPEC, not from the JAX code: plain loops, explicit normal equations for the payload
twist, and hand-written ray casts (ray-disc by the quadratic, ray-box by its four edges). It ignores
contacts: a test compares the JAX step to `move` only where the moved aggregate stays clear.
"""

import numpy as np

ARENA_HALF = (9.85, 4.85)
ROBOT_RADIUS = 0.085036758
PAYLOAD_RADIUS = 0.5
CYLINDER_RADIUS = 0.5
RING_RADIUS = 0.6
WHEEL_BASE = 0.14
NUM_RAYS = 24
RAY_ANGLES = np.deg2rad(7.5 + 15.0 * np.arange(NUM_RAYS))
ARGOS_CONTACT = 0.009889556
ARGOS_NUMERATOR = 0.0100527
ARGOS_OFFSET = 0.000163144

# Hit kinds returned by `ray_cast`, so a test can check what its states cover.
MISS, WALL, CYLINDER, GATE, ROBOT, PAYLOAD = range(6)


def wrap(angle):
    return (np.asarray(angle, np.float64) + np.pi) % (2 * np.pi) - np.pi


def perp(r):
    return np.array([-r[1], r[0]])


# --------------------------------------------------------------------------------------------
# motion


def payload_twist(offsets, headings, forward_speed, attached, slip_weight):
    """Weighted least-squares twist (vx, vy, omega) of the payload.

    Minimises sum_i (h_i . e_i)^2 + k (n_i . e_i)^2 over attached robots, with
    e_i = v + omega perp(r_i) - forward_i h_i, by its 3x3 normal equations.
    """
    a = np.zeros((3, 3))
    b = np.zeros(3)
    for i in range(len(headings)):
        if not attached[i]:
            continue
        h = np.array([np.cos(headings[i]), np.sin(headings[i])])
        n = perp(h)
        u = forward_speed[i] * h
        jac = np.column_stack([np.eye(2), perp(np.asarray(offsets[i], np.float64))])  # (2, 3)
        for direction, weight in ((h, 1.0), (n, slip_weight)):
            row = direction @ jac  # residual along `direction` = row . twist - direction . u
            a += weight * np.outer(row, row)
            b += weight * row * (direction @ u)
    if np.linalg.matrix_rank(a) < 3:
        return np.linalg.lstsq(a, b, rcond=None)[0]
    return np.linalg.solve(a, b)


def move(state, action, params):
    """One tick of motion without contacts.

    Args:
      state: dict of float64 arrays: payload_pos (2,), payload_angle (), robot_pos (N, 2),
        robot_heading (N,), wheel_speed (N, 2) cm/s, attached (N,) bool.
      action: (N, 2) wheel changes, cm/s.
      params: dict with dt, max_wheel_speed, max_wheel_delta, slip_weight.

    Returns:
      dict with the next payload_pos, payload_angle (wrapped), robot_pos, robot_heading (wrapped),
      wheel_speed and the twist (3,).
    """
    num = len(state["robot_heading"])
    attached = np.asarray(state["attached"], bool)
    action = np.where(np.isfinite(action), action, 0.0)
    delta = np.clip(action, -params["max_wheel_delta"], params["max_wheel_delta"])
    wheels = np.clip(
        state["wheel_speed"] + delta, -params["max_wheel_speed"], params["max_wheel_speed"]
    )
    wheels[~attached] = 0.0
    forward = np.array([(wheels[i, 0] + wheels[i, 1]) / 2 / 100.0 for i in range(num)])
    spin = np.array([(wheels[i, 1] - wheels[i, 0]) / 100.0 / WHEEL_BASE for i in range(num)])
    offsets = state["robot_pos"] - state["payload_pos"]
    twist = payload_twist(offsets, state["robot_heading"], forward, attached, params["slip_weight"])
    dt = params["dt"]
    pos = state["payload_pos"] + twist[:2] * dt
    dangle = twist[2] * dt
    rot = np.array([[np.cos(dangle), -np.sin(dangle)], [np.sin(dangle), np.cos(dangle)]])
    robots = np.array(state["robot_pos"], np.float64)
    for i in range(num):
        if attached[i]:
            robots[i] = pos + rot @ offsets[i]
    heading = np.array(state["robot_heading"], np.float64)
    for i in range(num):
        if attached[i]:
            heading[i] = heading[i] + spin[i] * dt
    return {
        "payload_pos": pos,
        "payload_angle": wrap(state["payload_angle"] + dangle),
        "robot_pos": robots,
        "robot_heading": wrap(heading),
        "wheel_speed": wheels,
        "twist": twist,
    }


def _box_distance(point, lo, hi):
    closest = np.clip(point, lo, hi)
    return np.linalg.norm(point - closest)


def clearance(payload_pos, robot_pos, attached, layout):
    """Smallest gap (metres, negative on overlap) between the aggregate and the world.

    The aggregate is the payload and the attached robots; the world is the walls, the cylinders,
    the gate's non-empty pieces and the detached robots.
    """
    bodies = [(np.asarray(payload_pos, np.float64), PAYLOAD_RADIUS)]
    bodies += [(robot_pos[i], ROBOT_RADIUS) for i in range(len(attached)) if attached[i]]
    gap = np.inf
    for centre, radius in bodies:
        for axis in range(2):
            gap = min(gap, ARENA_HALF[axis] - abs(centre[axis]) - radius)
        for c in layout["cylinders"]:
            gap = min(gap, np.linalg.norm(centre - c) - radius - CYLINDER_RADIUS)
        for lo, hi in zip(layout["gate_lo"], layout["gate_hi"], strict=True):
            if np.all(hi > lo):
                gap = min(gap, _box_distance(centre, lo, hi) - radius)
        for j in range(len(attached)):
            if not attached[j]:
                gap = min(gap, np.linalg.norm(centre - robot_pos[j]) - radius - ROBOT_RADIUS)
    return gap


# --------------------------------------------------------------------------------------------
# proximity sensors


def ray_disc(origin, direction, centre, radius):
    """Distance along a unit ray to a disc; 0 if the origin is inside; inf on a miss."""
    m = origin - centre
    c = m @ m - radius * radius
    if c <= 0.0:
        return 0.0
    b = m @ direction
    disc = b * b - c
    if disc < 0.0:
        return np.inf
    t = -b - np.sqrt(disc)  # origin outside: both roots share a sign, this is the nearer
    return t if t >= 0.0 else np.inf


def ray_box(origin, direction, lo, hi):
    """Distance along a unit ray to an axis-aligned box, by crossing its four edges."""
    if not np.all(hi > lo):
        return np.inf
    if np.all(origin >= lo) and np.all(origin <= hi):
        return 0.0
    best = np.inf
    for axis in range(2):
        other = 1 - axis
        if direction[axis] == 0.0:
            continue
        for face in (lo[axis], hi[axis]):
            t = (face - origin[axis]) / direction[axis]
            if t < 0.0:
                continue
            along = origin[other] + t * direction[other]
            if lo[other] <= along <= hi[other]:
                best = min(best, t)
    return best


def ray_walls(origin, direction):
    """Distance along a unit ray from inside the arena to its walls."""
    best = np.inf
    for axis in range(2):
        if direction[axis] > 0.0:
            best = min(best, (ARENA_HALF[axis] - origin[axis]) / direction[axis])
        elif direction[axis] < 0.0:
            best = min(best, (-ARENA_HALF[axis] - origin[axis]) / direction[axis])
    return max(best, 0.0)


def ray_cast(i, angle, state, layout):
    """(distance from robot i's surface, hit kind) of its ray at world angle `angle`."""
    direction = np.array([np.cos(angle), np.sin(angle)])
    origin = state["robot_pos"][i] + ROBOT_RADIUS * direction
    hits = [(ray_walls(origin, direction), WALL)]
    hits += [
        (ray_disc(origin, direction, c, CYLINDER_RADIUS), CYLINDER) for c in layout["cylinders"]
    ]
    hits += [
        (ray_box(origin, direction, lo, hi), GATE)
        for lo, hi in zip(layout["gate_lo"], layout["gate_hi"], strict=True)
    ]
    hits += [
        (ray_disc(origin, direction, state["robot_pos"][j], ROBOT_RADIUS), ROBOT)
        for j in range(len(state["robot_pos"]))
        if j != i
    ]
    hits.append((ray_disc(origin, direction, state["payload_pos"], PAYLOAD_RADIUS), PAYLOAD))
    return min(hits, key=lambda hit: hit[0])


def argos_reading(distance, proximity_range):
    if distance > proximity_range:
        return 0.0
    if distance < ARGOS_CONTACT:
        return 1.0
    return ARGOS_NUMERATOR / (distance + ARGOS_OFFSET)


FACING_HALF_ANGLE = np.deg2rad(60.0)


def readings(state, layout, proximity_range=2.0, facing_half_angle=FACING_HALF_ANGLE):
    """(N, 24) readings and (N, 24) hit kinds (MISS where out of range or zeroed).

    Rays within `facing_half_angle` of the direction to the payload are zeroed; a detached
    (failed) robot reads 0 on every ray.
    """
    num = len(state["robot_heading"])
    values = np.zeros((num, NUM_RAYS))
    kinds = np.full((num, NUM_RAYS), MISS)
    for i in range(num):
        if not state["attached"][i]:
            continue
        to_payload = state["payload_pos"] - state["robot_pos"][i]
        bearing = np.arctan2(to_payload[1], to_payload[0])
        for k in range(NUM_RAYS):
            angle = state["robot_heading"][i] + RAY_ANGLES[k]
            if abs(wrap(angle - bearing)) <= facing_half_angle:
                continue
            distance, kind = ray_cast(i, angle, state, layout)
            values[i, k] = argos_reading(distance, proximity_range)
            if distance <= proximity_range:
                kinds[i, k] = kind
    return values, kinds


def paper_reward(payload_before, payload_after, readings_after, goal, min_displacement=1e-4):
    """(N,) -2 + cos(payload->goal, displacement) - mean of each robot's readings."""
    displacement = np.asarray(payload_after, np.float64) - payload_before
    to_goal = np.asarray(goal, np.float64) - payload_before
    moved = np.linalg.norm(displacement)
    cosine = 0.0
    if moved >= min_displacement:
        cosine = displacement @ to_goal / (moved * np.linalg.norm(to_goal))
    return -2.0 + cosine - readings_after.mean(axis=-1)
