"""How far the payload still has to go to the goal, around the obstacles rather than through them.

The "progress" and "push" rewards pay the change of a route length. Straight at the goal, the
route ignores the obstacles, and a payload pressed against a cylinder or the gate's wall earns
as much for pushing into it as for going round. The routes here are lower bounds of the true
shortest path for the aggregate's bounding disc, cheap enough for every tick and continuous in
the position, so that the reward has no jumps to exploit.
"""

import jax
import jax.numpy as jnp

from jaxswarm.envs import geometry as geo

CYLINDER_CLEARANCE = geo.CYLINDER_RADIUS + geo.AGGREGATE_RADIUS  # closest approach of the centre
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
    low, high = gate_hi[0, 1] + clearance, gate_lo[1, 1] - clearance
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
