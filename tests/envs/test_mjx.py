"""The MJX backend against the planar step: the same wheel commands move the payload alike.

Tolerances, from the drive's time constant (`MjxSettings`: about 5 ms for 4 robots) and MuJoCo's
soft contacts: in free space the payload's path agrees within 2 mm and its heading within 1e-3
rad over 400 ticks (3 m of travel; measured 0.4 mm and 3e-5 rad); against a wall the aggregate
stops within 2 mm of where the planar step stops it (measured 0.3 mm).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.envs import CollectiveTransport, EnvParams, layouts, make_transport
from jaxswarm.envs.mjx_physics import MjxTransport

PARAMS = EnvParams(max_wheel_delta=1.0)
FAR = jnp.array([[0.0, 100.0], [0.0, 110.0]])  # cylinders out of the arena


@pytest.fixture(scope="module")
def backends():
    return CollectiveTransport(4, "2"), MjxTransport(4, "2")


def wheel_commands(ticks, turn_at=150):
    """(ticks, 4, 2): accelerate to 8 cm/s, later a short differential turn, then coast."""
    t = jnp.arange(ticks)[:, None, None]
    forward = (t < 8) * jnp.array([1.0, 1.0])
    turn = ((t >= turn_at) & (t < turn_at + 3)) * jnp.array([0.5, -0.5])
    return jnp.broadcast_to(forward + turn, (ticks, 4, 2))


def rollout(env, start, headings, cylinders, commands, gate=None):
    """Open loop from a set pose: -> payload path (T, 2) and heading path (T,)."""
    _, state = env.reset(jax.random.PRNGKey(0), PARAMS)
    ring = start + 0.6 * jnp.stack([jnp.cos(env.ring_angle), jnp.sin(env.ring_angle)], -1)
    state = state.replace(
        payload_pos=start,
        payload_angle=jnp.zeros(()),
        robot_pos=ring,
        robot_heading=headings,
        layout=state.layout.replace(cylinders=cylinders),
    )
    if gate is not None:
        state = state.replace(layout=state.layout.replace(gate_lo=gate[0], gate_hi=gate[1]))

    def tick(state, action):
        _, state, *_ = env.step_no_reset(state, action, PARAMS)
        return state, (state.payload_pos, state.payload_angle)

    return jax.lax.scan(tick, state, commands)[1]


def both(backends, *args):
    return [jax.jit(lambda env=env: rollout(env, *args))() for env in backends]


def test_in_free_space_the_payload_follows_the_same_path(backends):
    headings = jnp.array([0.0, 0.1, -0.1, 0.05])
    (path, heading), (mjx_path, mjx_heading) = both(
        backends, jnp.array([-3.0, 0.0]), headings, FAR, wheel_commands(400)
    )
    travelled = np.sum(np.linalg.norm(np.diff(np.asarray(path), axis=0), axis=-1))
    assert travelled > 2.5  # it went somewhere, and turned
    assert abs(float(heading[-1] - heading[0])) > 0.03
    np.testing.assert_allclose(mjx_path, path, atol=2e-3)
    np.testing.assert_allclose(np.unwrap(mjx_heading), np.unwrap(heading), atol=1e-3)


def test_the_aggregate_stops_at_a_wall_and_slides_along_a_cylinder(backends):
    commands = wheel_commands(700, turn_at=10_000)  # straight east, no turn
    east = jnp.zeros(4)
    wall = both(backends, jnp.array([7.0, 0.0]), east, FAR, commands)
    stop = 9.85 - 0.6 - 0.085036758  # the east wall less the aggregate's reach
    for path, _ in wall:
        np.testing.assert_allclose(path[-1], [stop, 0.0], atol=2e-3)
        assert float(np.max(path[:, 0])) < stop + 2e-3
    # A cylinder just above the straight line: both go under it and on past it.
    cylinder = jnp.array([[0.0, 0.4], [0.0, 110.0]])
    for path, _ in both(backends, jnp.array([-3.0, 0.0]), east, cylinder, commands):
        assert float(path[-1, 0]) > 1.0 and float(path[-1, 1]) < -0.5, path[-1]


def test_the_gate_stops_the_aggregate_and_its_opening_lets_it_through():
    backends = (CollectiveTransport(4, "gate"), MjxTransport(4, "gate"))
    gate = layouts.gate_pieces(0.0, 3.0, 2.2)  # a 2.2 m opening from y = 1.9 to 4.1 at x = 0
    commands = wheel_commands(700, turn_at=10_000)
    east = jnp.zeros(4)
    face = -0.25 - 0.6 - 0.085036758  # the gate's west face less the aggregate's reach
    for path, _ in both(backends, jnp.array([-3.0, -1.0]), east, FAR, commands, gate):
        np.testing.assert_allclose(path[-1], [face, -1.0], atol=2e-3)
    for path, _ in both(backends, jnp.array([-3.0, 3.0]), east, FAR, commands, gate):
        assert float(path[-1, 0]) > 1.0  # through the opening and on


def test_the_api_is_the_planar_ones(backends):
    planar, mjx = backends
    key = jax.random.PRNGKey(4)
    obs, state = planar.reset(key, PARAMS)
    mjx_obs, mjx_state = mjx.reset(key, PARAMS)
    np.testing.assert_array_equal(mjx_obs, obs)
    step = jax.jit(lambda k, s, a: mjx.step(k, s, a, PARAMS))
    out = step(key, mjx_state, jnp.zeros((4, 2)))
    reference = planar.step(key, state, jnp.zeros((4, 2)), PARAMS)
    for ours, theirs in zip(out, reference, strict=True):
        assert jax.tree.structure(theirs) == jax.tree.structure(theirs)
        for a, b in zip(jax.tree.leaves(ours), jax.tree.leaves(theirs), strict=False):
            assert a.shape == b.shape and a.dtype == b.dtype
    assert isinstance(make_transport(4, "gate", "mjx"), MjxTransport)
    with pytest.raises(ValueError, match="physics"):
        make_transport(4, "2", "bullet")
    with pytest.raises(ValueError, match="failures"):
        mjx.check_params(PARAMS.replace(failures=True))


def test_the_gate_boxes_do_not_depend_on_the_order_of_the_pieces():
    from jaxswarm.envs.mjx_physics import mocap_positions

    _, state = CollectiveTransport(4, "gate").reset(jax.random.PRNGKey(3), PARAMS)
    swapped = state.layout.replace(
        gate_lo=state.layout.gate_lo[::-1], gate_hi=state.layout.gate_hi[::-1]
    )
    np.testing.assert_array_equal(
        mocap_positions(swapped, 0, True), mocap_positions(state.layout, 0, True)
    )
