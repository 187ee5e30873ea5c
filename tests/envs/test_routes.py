"""The route lengths that "progress" and "push" measure progress along, checked by hand."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxswarm.envs import geometry as geo
from jaxswarm.envs import layouts, routes

GATE_X, OPENING_LOW = -2.0, 1.5
CLEARANCE = 0.685036758  # geometry.AGGREGATE_RADIUS
GOAL = np.array([4.5, 0.0], np.float32)


def _gate():
    return layouts.gate_pieces(GATE_X, (OPENING_LOW + 4.85) / 2, 4.85 - OPENING_LOW)


def test_gate_waypoint_follows_the_straight_line_when_clear_else_the_opening_edge():
    gate_lo, gate_hi = _gate()
    goal = GOAL

    def route(pos):
        waypoint, length = routes.gate_waypoint(np.float32(pos), goal, gate_lo, gate_hi)
        return np.asarray(waypoint), float(length)

    # Blocked: the straight line crosses x = -2 at y = -1.86; the route bends at the opening's
    # lower edge, inside it by the aggregate's radius.
    waypoint, length = route([-6.0, -3.0])
    np.testing.assert_allclose(waypoint, [GATE_X, OPENING_LOW + CLEARANCE], atol=1e-5)
    by_hand = np.hypot(4.0, OPENING_LOW + CLEARANCE + 3.0) + np.hypot(6.5, OPENING_LOW + CLEARANCE)
    np.testing.assert_allclose(length, by_hand, rtol=1e-5)
    assert length > np.hypot(10.5, 3.0) + 0.5
    # Clear: from (-6, 4.5) the straight line crosses at y = 2.79, inside the opening.
    waypoint, length = route([-6.0, 4.5])
    np.testing.assert_allclose(waypoint, [GATE_X, 4.5 - 4.0 / 10.5 * 4.5], atol=1e-5)
    np.testing.assert_allclose(length, np.hypot(10.5, 4.5), rtol=1e-5)
    # Past the gate the goal is the waypoint and the route is straight.
    waypoint, length = route([-1.0, -3.0])
    np.testing.assert_allclose(waypoint, goal)
    np.testing.assert_allclose(length, np.hypot(5.5, 3.0), rtol=1e-5)
    # The route is 1-Lipschitz in the position (the shortest of paths through the opening),
    # also where the straight line stops being clear: no jumps for the reward to exploit.
    ys = np.linspace(-4.0, 4.5, 400)
    lengths = np.array([route([-6.0, y])[1] for y in ys])
    assert np.all(np.abs(np.diff(lengths)) <= np.diff(ys) * (1 + 1e-4))
    # A layout may list the gate's pieces in either order: the same opening, the same route.
    swapped = routes.gate_waypoint(np.float32([-6.0, -3.0]), goal, gate_lo[::-1], gate_hi[::-1])
    np.testing.assert_allclose(swapped[0], [GATE_X, OPENING_LOW + CLEARANCE], atol=1e-5)


def test_around_disc_is_tangents_and_arc_when_blocked_else_straight():
    centre, radius = np.zeros(2, np.float32), 1.0

    def length(pos, goal):
        return float(routes.around_disc(np.float32(pos), np.float32(goal), centre, radius))

    # Head-on from 3 m each side: two tangents of sqrt(3^2 - 1) and the arc between them.
    by_hand = 2 * np.sqrt(8.0) + radius * (np.pi - 2 * np.arccos(1 / 3))
    np.testing.assert_allclose(length([-3, 0], [3, 0]), by_hand, rtol=1e-5)
    # A segment that passes 1.05 m from the centre is clear: the straight distance.
    np.testing.assert_allclose(length([-3, 1.05], [3, 1.05]), 6.0, rtol=1e-6)
    # Grazing at 0.95 m it is blocked, and only just longer than straight.
    grazing = length([-3, 0.95], [3, 0.95])
    assert 6.0 < grazing < 6.0 + 0.01
    # Inside the disc (the payload can press closer than its bounding disc) counts as on the rim.
    np.testing.assert_allclose(length([-0.5, 0], [3, 0]), length([-1, 0], [3, 0]), rtol=1e-6)
    # Continuous and 1-Lipschitz across the blocked band, where the reward would see any jump.
    ys = np.linspace(-3.0, 3.0, 1201)
    lengths = np.array([length([-3, y], [3, 0]) for y in ys])
    assert np.all(np.abs(np.diff(lengths)) <= np.diff(ys) * (1 + 1e-3))
    np.testing.assert_allclose(lengths[[0, -1]], np.hypot(6, 3), rtol=1e-6)  # clear at 1.34 m
    assert lengths.max() > 6.33


def test_around_obstacles_is_the_longest_single_detour_and_leads_round():
    cylinders = np.array([[0.0, 0.0], [-2.0, 3.0]], np.float32)
    goal = np.float32([3.0, 0.0])

    def length(pos):
        return routes.around_obstacles(pos, goal, cylinders)

    pos = np.float32([-3.0, 0.1])
    each = [float(routes.around_disc(pos, goal, c, routes.CYLINDER_CLEARANCE)) for c in cylinders]
    np.testing.assert_allclose(float(length(pos)), max(each), rtol=1e-6)
    # No obstacles: the straight distance and the straight direction.
    none = np.zeros((0, 2), np.float32)
    np.testing.assert_allclose(float(routes.around_obstacles(pos, goal, none)), 6.0008, atol=1e-4)
    straight, _ = routes.heading(lambda at: routes.around_obstacles(at, goal, none), pos)
    np.testing.assert_allclose(straight, (goal - pos) / np.linalg.norm(goal - pos), atol=1e-6)
    # A little above the line through the cylinder the route leads up and round it: the
    # direction is the tangent from the payload to the cylinder's clearance circle.
    lead = np.asarray(routes.heading(length, pos)[0])
    to_centre = -pos / np.linalg.norm(pos)
    tangent_angle = np.arcsin(routes.CYLINDER_CLEARANCE / np.linalg.norm(pos))
    assert lead[1] > 0.3
    np.testing.assert_allclose(np.arccos(lead @ to_centre), tangent_angle, atol=1e-3)
    np.testing.assert_allclose(np.linalg.norm(lead), 1.0, atol=1e-5)
    # Pressed against the cylinder, inside its clearance: finite, and along the rim.
    pressed = np.float32([-1.05, 0.2])
    lead = np.asarray(routes.heading(length, pressed)[0])
    assert np.all(np.isfinite(lead)) and np.linalg.norm(lead) <= 1.0 + 1e-6
    assert abs(lead @ (pressed / np.linalg.norm(pressed))) < 0.05 and lead[1] > 0.9
    # With the gate too it is never shorter than the gate's own route.
    gate_lo, gate_hi = _gate()
    at = np.float32([-6.0, -3.0])
    with_gate = float(routes.around_obstacles(at, GOAL, none, gate_lo, gate_hi))
    np.testing.assert_allclose(
        with_gate, float(routes.gate_waypoint(at, GOAL, gate_lo, gate_hi)[1])
    )
    assert float(geo.safe_norm(jnp.asarray(GOAL - at))) < with_gate


# Jitted once per cylinder count: eager calls of the route cost a second each on a busy machine.
_route = jax.jit(routes.shortest_path)
_routes_along = jax.jit(jax.vmap(routes.shortest_path, in_axes=(0, None, None)))
_heading = jax.jit(
    lambda pos, goal, cylinders: routes.heading(
        lambda at: routes.shortest_path(at, goal, cylinders), pos
    )[0]
)


def _shortest(pos, goal, cylinders):
    return float(_route(np.float32(pos), np.float32(goal), np.float32(cylinders)))


def _lead(pos, goal, cylinders):
    """The unit direction in which `shortest_path` falls fastest at `pos`."""
    return np.asarray(_heading(np.float32(pos), np.float32(goal), np.float32(cylinders)))


CLEAR = routes.PAYLOAD_CLEARANCE  # 1 m: cylinder and payload radii
SLIVER = np.cos(np.pi / routes.POLYGON_CORNERS)  # the first leg may cut that far into a disc


def test_shortest_path_round_one_cylinder_lies_between_its_disc_and_the_polygon():
    cylinders = np.array([[0.0, 0.0]], np.float32)
    goal = np.float32([4.0, 0.0])
    for pos in ([-4.0, 0.0], [-4.0, 0.5], [-1.5, -0.3]):
        pos = np.float32(pos)
        length = _shortest(pos, goal, cylinders)
        inner = float(routes.around_disc(pos, goal, cylinders[0], CLEAR * SLIVER))
        polygon = float(routes.around_disc(pos, goal, cylinders[0], CLEAR / SLIVER))
        assert inner - 1e-4 <= length <= polygon + 1e-4, (pos, inner, length, polygon)
    assert _shortest([-4.0, 0.0], goal, cylinders) > 8.0 + 0.2  # head-on: the way round
    # Clear of the disc it is the straight distance, exactly.
    np.testing.assert_allclose(_shortest([-4.0, 1.1], [4.0, 1.1], cylinders), 8.0, rtol=1e-6)
    # Pressed a little into the disc (contacts leave a small overlap): still the way round,
    # not the straight line through the cylinder, and a direction along the rim.
    pressed = np.float32([-0.98, 0.1])
    assert _shortest(pressed, goal, cylinders) > np.linalg.norm(goal - pressed) + 0.5
    lead = _lead(pressed, goal, cylinders)
    assert np.all(np.isfinite(lead)) and lead[1] > 0.9
    # On the rim, a little round from head-on, the route leads on round: along the rim, not
    # off it (each side's nearest corner is behind).
    for angle in np.deg2rad([150.0, 170.0, 190.0]):
        rim = np.float32([np.cos(angle), np.sin(angle)])
        lead = _lead(rim, goal, cylinders)
        assert abs(lead @ rim) < 0.4 and lead[1] * np.sign(np.sin(angle)) > 0.8


def test_shortest_path_leads_out_of_a_pocket_that_single_detours_lead_into():
    # Two cylinders 1.8 m apart: the payload (1 m across) does not fit between them, and the
    # pocket in front of the gap is a dead end. Going round one cylinder alone ignores that.
    cylinders = np.array([[0.0, 0.9], [0.0, -0.9]], np.float32)
    goal = np.float32([5.0, 0.0])
    pocket = np.float32([-1.2, 0.1])  # off the middle, where both ways round tie
    one_by_one = float(routes.around_obstacles(pocket, goal, cylinders))
    shortest = _shortest(pocket, goal, cylinders)
    # Out and round the pair: through a point past either cylinder's far edge at least.
    edge = 0.9 + CLEAR * SLIVER
    round_pair = np.hypot(1.2, edge) + np.hypot(5.0, edge)
    assert shortest > round_pair > one_by_one + 1.0
    # Heading along the route leads out of the pocket, round the upper cylinder (the nearer
    # way), and shortens the route; straight at the goal would be into the gap.
    lead = _lead(pocket, goal, cylinders)
    assert lead[1] > 0.9
    assert _shortest(pocket + 0.05 * lead, goal, cylinders) < shortest - 0.04
    # Nearly continuous across the pocket's mouth and the band where the straight line gets
    # blocked: it changes no faster than the position, but for steps of about 1 cm where a
    # first leg through a sliver starts or stops seeing a corner.
    ys = np.linspace(-4.0, 4.0, 801)
    line = np.stack([np.full_like(ys, -2.5), ys], axis=-1).astype(np.float32)
    lengths = np.asarray(_routes_along(line, goal, cylinders), np.float64)
    steps = np.abs(np.diff(lengths)) - np.diff(ys)
    assert np.all(steps <= 0.012) and np.mean(steps > 1e-3) < 0.01
    # Far to one side the straight line is clear.
    np.testing.assert_allclose(lengths[0], np.hypot(7.5, 4.0), rtol=1e-6)


def test_shortest_path_goes_round_the_side_that_the_wall_leaves_open():
    # A cylinder 1.35 m from the top wall: the payload (its centre 1 m from the cylinder's and
    # 0.5 m from the wall) cannot pass above it. From above its centre line the shorter way
    # round is over the top, so the route must be the longer one below.
    cylinders = np.array([[0.0, 3.5]], np.float32)
    pos, goal = np.float32([-4.0, 4.0]), np.float32([4.0, 4.0])
    over_the_top = float(routes.around_disc(pos, goal, cylinders[0], CLEAR))
    below = 2 * np.hypot(4.0, 4.0 - 3.5 + CLEAR * SLIVER)  # through the lowest point
    length = _shortest(pos, goal, cylinders)
    assert length > below > over_the_top + 0.3
    # The corners above the cylinder are out of the arena and count for nothing.
    corners, to_goal = routes.cylinder_graph(goal, cylinders)
    above = np.asarray(corners)[:, 1] > 4.85 - geo.PAYLOAD_RADIUS
    assert above.any() and np.all(np.isinf(np.asarray(to_goal)[above]))
    # Without cylinders: the straight distance.
    none = np.zeros((0, 2), np.float32)
    np.testing.assert_allclose(_shortest([-4.0, 1.0], [4.0, -1.0], none), np.hypot(8, 2), rtol=1e-6)
