"""How far the payload still has to go to the goal, around the obstacles rather than through them.

The "progress" and "push" rewards pay the change of a route length. Straight at the goal, the
route ignores the obstacles, and a payload pressed against a cylinder or the gate's wall earns
as much for pushing into it as for going round. `gate_waypoint` and `around_obstacles` are lower
bounds of the true shortest path for the aggregate's bounding disc, cheap enough for every tick
and continuous in the position, so that the reward has no jumps to exploit. `shortest_path` goes
round every cylinder at once, on polygons (within 8% of the arcs, with steps of about a
centimetre), along a visibility graph of the layout (`cylinder_graph`, which costs several
ticks: the environment draws it once with the layout, `EnvState.route_graph`).
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxswarm.envs import geometry as geo

CYLINDER_CLEARANCE = geo.CYLINDER_RADIUS + geo.AGGREGATE_RADIUS  # closest approach of the centre
# `shortest_path` keeps the payload's own disc clear instead: the physics never lets the payload
# centre closer than this, so every position it reaches is outside every clearance disc, where
# the route is continuous. (With the bounding disc, positions wedged where two discs overlap
# are reachable, and the route jumps there.) Turned the right way, the aggregate is hardly
# wider than its payload (2 x 0.685 x cos 45 = 0.97 m across), so it passes the gaps this admits.
PAYLOAD_CLEARANCE = geo.CYLINDER_RADIUS + geo.PAYLOAD_RADIUS
_EDGE = 1e-6  # keeps arccos and sqrt away from where their gradients are infinite


def gate_waypoint(pos, goal, gate_lo, gate_hi, clearance=geo.AGGREGATE_RADIUS):
    """Where a disc of radius `clearance` at `pos` must cross the gate on its way to `goal`.

    The point on the gate's centre line, inside the opening by `clearance`, closest to where the
    straight line from `pos` to `goal` crosses it: the straight line's own crossing when the disc
    fits through there. The goal itself once `pos` has passed the centre line, or when `pos` and
    the goal are on the same side of it.

    Returns:
      waypoint (2,), and the length of the shortest route through it: |pos - waypoint| +
      |waypoint - goal|. It equals the straight distance whenever the straight line is clear, and
      it is continuous in `pos` (the crossing has to lie in the opening).
    """
    gate_x = (gate_lo[0, 0] + gate_hi[0, 0]) / 2
    # The opening runs from the lower piece's top to the upper piece's bottom, whichever order
    # the layout lists the pieces in.
    low = jnp.minimum(gate_hi[0, 1], gate_hi[1, 1]) + clearance
    high = jnp.maximum(gate_lo[0, 1], gate_lo[1, 1]) - clearance
    low, high = jnp.minimum(low, (low + high) / 2), jnp.maximum(high, (low + high) / 2)
    before = (pos[0] < gate_x) & (goal[0] > gate_x)
    along = (gate_x - pos[0]) / jnp.where(before, goal[0] - pos[0], 1.0)
    crossing_y = pos[1] + jnp.clip(along, 0.0, 1.0) * (goal[1] - pos[1])
    waypoint = jnp.where(before, jnp.stack([gate_x, jnp.clip(crossing_y, low, high)]), goal)
    route = geo.safe_norm(waypoint - pos) + geo.safe_norm(goal - waypoint)
    return waypoint, route


def around_disc(pos, goal, centre, radius):
    """() length of the shortest path from `pos` to `goal` that stays outside one disc.

    The straight distance when the segment misses the disc; else the two tangents and the arc
    between them, on the shorter side. A `pos` inside the disc (the payload can press closer
    than the aggregate's bounding disc) counts as on its rim, so that the path goes round.
    """
    to_pos, to_goal = pos - centre, goal - centre
    from_centre = jnp.maximum(geo.safe_norm(to_pos), radius)
    goal_from_centre = jnp.maximum(geo.safe_norm(to_goal), radius)
    # atan2 rather than arccos of a cosine: its gradient stays right close to a head-on line.
    cross = to_pos[0] * to_goal[1] - to_pos[1] * to_goal[0]
    angle = jnp.arctan2(jnp.abs(cross), jnp.sum(to_pos * to_goal))

    def tangent(distance):  # (length, angle at the centre) of the tangent from that distance
        ratio = jnp.minimum(radius / distance, 1.0 - _EDGE)
        return distance * jnp.sqrt(1.0 - ratio**2), jnp.arccos(ratio)

    pos_tangent, pos_angle = tangent(from_centre)
    goal_tangent, goal_angle = tangent(goal_from_centre)
    arc = angle - pos_angle - goal_angle  # > 0 exactly when the segment cuts the disc
    wrapped = pos_tangent + goal_tangent + radius * jnp.maximum(arc, 0.0)
    return jnp.where(arc > 0.0, wrapped, geo.safe_norm(goal - pos))


def around_obstacles(pos, goal, cylinders, gate_lo=None, gate_hi=None):
    """() the longest of the routes round each single obstacle: still a lower bound of the
    shortest path round all of them, and continuous, unlike following whichever obstacle is
    nearest. cylinders (num_cylinders, 2); gate_lo, gate_hi (2, 2) or None for no gate."""
    straight = geo.safe_norm(goal - pos)
    around = jax.vmap(around_disc, in_axes=(None, None, 0, None))(
        pos, goal, cylinders, CYLINDER_CLEARANCE
    )
    route = jnp.maximum(straight, jnp.max(around, initial=-jnp.inf))
    if gate_lo is not None:
        route = jnp.maximum(route, gate_waypoint(pos, goal, gate_lo, gate_hi)[1])
    return route


def heading(route_length, pos):
    """((2,) the direction in which `route_length(pos)` falls fastest, () route_length(pos)).

    The direction is a unit vector (inside a cylinder's clearance the gradient is steeper than
    1, and is scaled down to it). Exactly head-on to a cylinder, where both ways round are
    equally long, it takes one of them.
    """
    length, uphill = jax.value_and_grad(route_length)(pos)
    return -uphill / jnp.maximum(geo.safe_norm(uphill), 1.0), length


# Corners of the polygon that stands in for each cylinder's clearance disc in `shortest_path`:
# the polygon circumscribes the disc, so a path along its edges never cuts it, and is at most
# 1/cos(pi/8) - 1 = 8% longer round the disc than the arc.
POLYGON_CORNERS = 8
_GRAZE = 1e-4  # metres a segment may dip into a clearance disc: tangent edges touch it exactly


def _segment_depth(start, end, centres):
    """(C,) how close the segment start-end comes to each centre (C, 2)."""
    along = end - start
    t = jnp.sum((centres - start) * along, axis=-1) / jnp.maximum(jnp.sum(along * along), 1e-12)
    closest = start + jnp.clip(t, 0.0, 1.0)[:, None] * along
    return geo.safe_norm(centres - closest)


class RouteGraph(NamedTuple):
    """A layout's visibility graph for `shortest_path` (`cylinder_graph`)."""

    corners: jax.Array  # (C * corners, 2) float32, polygon corners round the clearance discs
    to_goal: jax.Array  # (C * corners,) float32, shortest length on to the goal; inf if none


def cylinder_graph(goal, cylinders, clearance=PAYLOAD_CLEARANCE, corners=POLYGON_CORNERS):
    """The corners of a polygon round every cylinder's clearance disc, and from each corner the
    length of the shortest path to `goal` along corners that see each other.

    A corner counts only if the payload fits there: outside every other clearance disc and
    inside the arena by the payload's radius (the arena is convex, so a segment between two
    corners inside it stays inside). The lengths come from Bellman-Ford relaxation, run until
    nothing changes. It depends on the layout alone, not on where the payload is.

    Returns:
      a RouteGraph: to_goal is inf for a corner that cannot reach the goal (or does not count).
    """
    angles = 2 * jnp.pi * jnp.arange(corners) / corners
    rim = clearance / jnp.cos(jnp.pi / corners)
    nodes = (cylinders[:, None, :] + rim * geo.unit(angles)[None]).reshape(-1, 2)
    inside = geo.ARENA_HALF_EXTENT - geo.PAYLOAD_RADIUS
    clear = jax.vmap(lambda n: geo.safe_norm(cylinders - n))(nodes) >= clearance - _GRAZE
    usable = jnp.all(jnp.abs(nodes) <= inside, axis=-1) & jnp.all(clear, axis=-1)

    def visible(start, end):
        return jnp.all(_segment_depth(start, end, cylinders) >= clearance - _GRAZE)

    # Each pair once (sight is symmetric): half the segment tests, the bulk of the cost.
    first, second = np.triu_indices(nodes.shape[0], 1)
    sight = jax.vmap(visible)(nodes[first], nodes[second])
    sight = sight & usable[first] & usable[second]
    lengths = jnp.where(sight, geo.safe_norm(nodes[first] - nodes[second]), jnp.inf)
    edge = jnp.full((nodes.shape[0],) * 2, jnp.inf).at[first, second].set(lengths)
    edge = jnp.minimum(edge, edge.T)
    direct = jax.vmap(lambda n: visible(n, goal))(nodes) & usable
    to_goal = jnp.where(direct, geo.safe_norm(goal - nodes), jnp.inf)

    def relax(carry):
        distance, _ = carry
        relaxed = jnp.minimum(distance, jnp.min(edge + distance[None, :], axis=-1, initial=jnp.inf))
        return relaxed, jnp.any(relaxed < distance)

    to_goal, _ = jax.lax.while_loop(lambda carry: carry[1], relax, (to_goal, jnp.array(True)))
    return RouteGraph(nodes, to_goal)


def shortest_path(
    pos,
    goal,
    cylinders,
    graph=None,
    gate_lo=None,
    gate_hi=None,
    clearance=PAYLOAD_CLEARANCE,
    corners=POLYGON_CORNERS,
):
    """() length of the shortest path from `pos` to `goal` round every cylinder's clearance disc
    (each disc as its circumscribed polygon, `cylinder_graph`): straight when the segment is
    clear, else to a corner in sight and on along the corners.

    Unlike `around_obstacles`, it knows where two or more cylinders close a passage, so the
    route leads out of the pocket between them instead of into it. A `pos` pressed a little
    into a clearance disc (contacts leave a small overlap) may leave along any segment that goes
    no deeper into that disc. If it sees no corner at all (only where discs overlap, which the
    payload does not reach), the straight distance stands in.

    `graph`: cylinder_graph(goal, cylinders), when the caller has it already (the environment
    draws it with the layout: it costs several times a whole tick).
    gate_lo, gate_hi (2, 2), or None for no gate: never shorter than the gate's own route.
    """
    if graph is None:
        graph = cylinder_graph(goal, cylinders, clearance, corners)
    nodes, to_goal = graph
    # The graph is the layout's: a position's gradient flows through its own first leg only.
    to_goal = jax.lax.stop_gradient(to_goal)
    # The first leg may cut the sliver between a disc and its polygon: from a position on the
    # rim, the corners ahead are seen only so, and the route then leads along the rim rather
    # than off it to the corner behind.
    sliver = np.cos(np.pi / corners)
    own_clearance = jnp.minimum(clearance, geo.safe_norm(cylinders - pos)) * sliver - _GRAZE

    def visible(end):
        return jnp.all(_segment_depth(pos, end, cylinders) >= own_clearance)

    straight = geo.safe_norm(goal - pos)
    via = jnp.where(jax.vmap(visible)(nodes), geo.safe_norm(nodes - pos) + to_goal, jnp.inf)
    route = jnp.minimum(jnp.where(visible(goal), straight, jnp.inf), jnp.min(via, initial=jnp.inf))
    route = jnp.where(jnp.isfinite(route), route, straight)
    if gate_lo is not None:
        route = jnp.maximum(route, gate_waypoint(pos, goal, gate_lo, gate_hi)[1])
    return route
