"""Random layouts: where the payload starts, where the obstacles stand, who fails and when."""

import jax
import jax.numpy as jnp
from flax import struct

from jaxswarm.envs import geometry as geo

PAYLOAD_START_LO = jnp.array([-9.115, -4.115])
PAYLOAD_START_HI = jnp.array([-5.885, 4.115])
OBSTACLE_ZONE_X = (-5.0, 0.0)
OBSTACLE_ZONE_Y = (-4.115, 4.115)
ARENA_HEIGHT = 2 * 4.85
# Obstacles are redrawn (up to this many candidates, first valid one kept) when they would touch
# the aggregate's start: the payload zone and the obstacle zone overlap by about half a metre.
NUM_CANDIDATES = 8
START_CLEARANCE = 0.05
NEVER = jnp.iinfo(jnp.int32).max  # failure tick of a robot that never fails


@struct.dataclass
class Layout:
    """Static obstacles of one episode."""

    cylinders: jax.Array  # (num_cylinders, 2) float32 centres, metres
    gate_lo: jax.Array  # (2, 2) float32 lower-left corners of the gate's two wall pieces
    gate_hi: jax.Array  # (2, 2) float32 upper-right corners; lo == hi on an axis means no piece


def _first_valid(candidates, valid):
    """(K, ...) candidates, (K,) bool -> the first valid one, else the last candidate."""
    index = jnp.where(jnp.any(valid), jnp.argmax(valid), candidates.shape[0] - 1)
    return candidates[index]


def sample_cylinders(key, payload_pos, num_cylinders):
    """Uniform cylinder centres in the obstacle zone, clear of the aggregate's start disc."""
    lo = jnp.array([OBSTACLE_ZONE_X[0], OBSTACLE_ZONE_Y[0]])
    hi = jnp.array([OBSTACLE_ZONE_X[1], OBSTACLE_ZONE_Y[1]])
    candidates = jax.random.uniform(key, (num_cylinders, NUM_CANDIDATES, 2), minval=lo, maxval=hi)
    clearance = geo.AGGREGATE_RADIUS + geo.CYLINDER_RADIUS + START_CLEARANCE
    valid = jnp.linalg.norm(candidates - payload_pos, axis=-1) > clearance
    return jax.vmap(_first_valid)(candidates, valid)


def gate_pieces(gate_x, opening_centre, opening):
    """The gate's two wall pieces as boxes (2, 2) lo and hi, empty where the opening reaches."""
    half_height = ARENA_HEIGHT / 2
    x_lo, x_hi = gate_x - geo.GATE_HALF_THICKNESS, gate_x + geo.GATE_HALF_THICKNESS
    gap_lo = jnp.maximum(opening_centre - opening / 2, -half_height)
    gap_hi = jnp.minimum(opening_centre + opening / 2, half_height)
    lo = jnp.array([[x_lo, -half_height], [x_lo, gap_hi]])
    hi = jnp.array([[x_hi, gap_lo], [x_hi, half_height]])
    return lo, hi


def sample_gate(key, payload_pos, opening):
    """A gate at x ~ U[-5, 0] (clear of the start) with an opening of `opening` metres."""
    key_x, key_centre = jax.random.split(key)
    xs = jax.random.uniform(
        key_x, (NUM_CANDIDATES,), minval=OBSTACLE_ZONE_X[0], maxval=OBSTACLE_ZONE_X[1]
    )
    left_face = payload_pos[0] + geo.AGGREGATE_RADIUS + START_CLEARANCE + geo.GATE_HALF_THICKNESS
    gate_x = _first_valid(xs, xs > left_face)
    opening = jnp.minimum(opening, ARENA_HEIGHT)
    slack = (ARENA_HEIGHT - opening) / 2
    centre = jax.random.uniform(key_centre, (), minval=-slack, maxval=slack)
    return gate_pieces(gate_x, centre, opening)


def no_gate(num_pieces=2):
    empty = jnp.zeros((num_pieces, 2))
    return empty, empty


def sample_failure_ticks(key, num_robots, probability, max_fraction, max_tick):
    """Tick at which each robot fails, or NEVER.

    As the paper draws them: each robot fails with `probability`, but never more than
    floor(max_fraction * N) of them (a random subset of the drawn ones is kept when more are
    drawn); each failure comes at a tick drawn uniformly from [0, max_tick].
    """
    key_fail, key_order, key_tick = jax.random.split(key, 3)
    drawn = jax.random.bernoulli(key_fail, probability, (num_robots,))
    # Rank the drawn robots in a random order (the others after them) and keep the first ones.
    priority = jnp.where(drawn, jax.random.uniform(key_order, (num_robots,)), 2.0)
    rank = jnp.argsort(jnp.argsort(priority))
    fails = drawn & (rank < jnp.floor(max_fraction * num_robots))
    ticks = jax.random.randint(key_tick, (num_robots,), 0, max_tick + 1)
    return jnp.where(fails, ticks, NEVER).astype(jnp.int32)
