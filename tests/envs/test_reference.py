"""The JAX step against the float64 NumPy reference of `reference.py`, state by state."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref

from jaxswarm.envs import CollectiveTransport
from jaxswarm.envs import dynamics

POS_ATOL = 1e-5  # metres
ANGLE_ATOL = 1e-5  # radians
READING_ATOL = 1e-4
CLEAR = 1e-4  # metres of clearance under which the JAX step may have resolved a contact


def _np_state(state, i=None):
    """One JAX state (or the i-th of a stacked batch) as the reference's float64 dict."""
    pick = (lambda x: np.asarray(x)) if i is None else (lambda x: np.asarray(x)[i])
    time, fail_tick = pick(state.time), pick(state.fail_tick)
    state_dict = {
        name: pick(getattr(state, name)).astype(np.float64)
        for name in ("payload_pos", "payload_angle", "robot_pos", "robot_heading", "wheel_speed")
    }
    state_dict["attached"] = time < fail_tick
    layout = {
        "cylinders": pick(state.layout.cylinders).astype(np.float64),
        "gate_lo": pick(state.layout.gate_lo).astype(np.float64),
        "gate_hi": pick(state.layout.gate_hi).astype(np.float64),
    }
    return state_dict, layout


def _ref_params(params):
    return {
        "dt": float(params.dt),
        "max_wheel_speed": float(params.max_wheel_speed),
        "max_wheel_delta": float(params.max_wheel_delta),
        "slip_weight": float(params.slip_weight),
    }


def _stack(states):
    return jax.tree.map(lambda *xs: jnp.asarray(np.stack(xs)), *states)


def _make_probe(env, params):
    """Jitted, vmapped (state, action) -> (moved state, readings of the state)."""

    def probe(state, action):
        return env._move(state, action, params)[0], env.readings(state, params)

    return jax.jit(jax.vmap(probe))


def _compare(env, params, states, actions, moved, readings, require_moves=1):
    """Checks every state of a batch against the reference; returns the hit kinds seen."""
    rp = _ref_params(params)
    kinds_seen = []
    num_moves = 0
    for b in range(actions.shape[0]):
        state, layout = _np_state(states, b)
        want_readings, kinds = ref.readings(state, layout, float(params.proximity_range))
        kinds_seen.append(kinds)
        np.testing.assert_allclose(
            np.asarray(readings[b]), want_readings, atol=READING_ATOL, rtol=1e-4,
            err_msg=f"readings of state {b}",
        )
        want = ref.move(state, np.asarray(actions[b], np.float64), rp)
        got, _ = _np_state(moved, b)
        np.testing.assert_allclose(got["wheel_speed"], want["wheel_speed"], atol=1e-5)
        np.testing.assert_allclose(
            ref.wrap(got["robot_heading"] - want["robot_heading"]), 0.0, atol=ANGLE_ATOL
        )
        gap = ref.clearance(want["payload_pos"], want["robot_pos"], state["attached"], layout)
        if gap > CLEAR:
            num_moves += 1
            np.testing.assert_allclose(
                got["payload_pos"], want["payload_pos"], atol=POS_ATOL, rtol=0,
                err_msg=f"payload of state {b}",
            )
            np.testing.assert_allclose(
                ref.wrap(got["payload_angle"] - want["payload_angle"]), 0.0, atol=ANGLE_ATOL
            )
            np.testing.assert_allclose(got["robot_pos"], want["robot_pos"], atol=POS_ATOL, rtol=0)
    assert num_moves >= require_moves
    return np.concatenate([k.reshape(-1) for k in kinds_seen])


# --------------------------------------------------------------------------------------------
# a short random rollout, 8 robots, 2 cylinders


@pytest.fixture(scope="module")
def env8():
    env = CollectiveTransport(num_robots=8, obstacles="2")
    params = env.default_params.replace(max_wheel_delta=1.0)
    return env, params, _make_probe(env, params)


@pytest.fixture(scope="module")
def rollout8(env8):
    env, params, _ = env8
    num_envs, num_ticks = 3, 40
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.5, 1.5, (num_ticks, num_envs, env.num_robots, 2)).astype(np.float32)
    wheels = rng.uniform(-10, 10, (num_envs, env.num_robots, 2)).astype(np.float32)

    @jax.jit
    def run(keys, wheels, actions):
        def one(key, wheels, actions):
            _, state = env.reset(key, params)
            state = state.replace(wheel_speed=wheels)

            def body(state, x):
                key, action = x
                obs, next_state, reward, _, _, info = env.step(key, state, action, params)
                return next_state, (state, reward, info)

            return jax.lax.scan(body, state, (jax.random.split(key, num_ticks), actions))[1]

        return jax.vmap(one, in_axes=(0, 0, 1), out_axes=1)(keys, wheels, actions)

    states, rewards, infos = run(jax.random.split(jax.random.key(3), num_envs), wheels, actions)
    flat = lambda x: np.asarray(x).reshape((-1, *x.shape[2:]))
    return (
        jax.tree.map(flat, states),
        flat(actions),
        flat(rewards),
        jax.tree.map(flat, infos),
    )


def test_rollout_matches_reference(env8, rollout8):
    env, params, probe = env8
    states, actions, _, infos = rollout8
    moved, readings = probe(jax.tree.map(jnp.asarray, states), jnp.asarray(actions))
    # The step's own pre-reset payload is the one `_move` gives.
    np.testing.assert_array_equal(np.asarray(infos.payload_pos), np.asarray(moved.payload_pos))
    kinds = _compare(env, params, states, actions, moved, readings, require_moves=len(actions) // 2)
    assert np.sum(kinds == ref.WALL) > 100


def test_rollout_rewards_and_final_obs_match_reference(env8, rollout8):
    env, params, probe = env8
    states, actions, rewards, infos = rollout8
    moved, _ = probe(jax.tree.map(jnp.asarray, states), jnp.asarray(actions))
    goal = np.asarray(params.goal, np.float64)
    for b in range(len(actions)):
        after, layout = _np_state(moved, b)
        want_readings, _ = ref.readings(after, layout)
        final = np.asarray(infos.final_obs[b])
        np.testing.assert_allclose(final[:, 7:], want_readings, atol=READING_ATOL, rtol=1e-4)
        before = np.asarray(states.payload_pos[b], np.float64)
        want = ref.paper_reward(before, after["payload_pos"], want_readings, goal)
        np.testing.assert_allclose(rewards[b], want, atol=1e-4, err_msg=f"reward {b}")


# --------------------------------------------------------------------------------------------
# constructed states next to walls, cylinders, a failed robot and gate pieces


def _template(env, params):
    """A reset state to overwrite (jitted: eager JAX would compile every primitive)."""
    state = jax.jit(env.reset)(jax.random.key(0), params)[1]
    return jax.tree.map(np.asarray, state)


def _aggregate(rng, num_robots, payload_pos):
    angle = rng.uniform(-np.pi, np.pi)
    ring = 2 * np.pi * np.arange(num_robots) / num_robots
    robots = payload_pos + ref.RING_RADIUS * np.stack(
        [np.cos(angle + ring), np.sin(angle + ring)], -1
    )
    return {
        "payload_pos": payload_pos,
        "payload_angle": angle,
        "robot_pos": robots,
        "robot_heading": rng.uniform(-np.pi, np.pi, num_robots),
        "wheel_speed": rng.uniform(-10, 10, (num_robots, 2)),
    }


def _near_wall_payload(rng):
    """A payload centre whose aggregate is 3 mm to 0.6 m from one or two walls."""
    reach = ref.RING_RADIUS + ref.ROBOT_RADIUS
    pos = rng.uniform([-9.85 + reach, -4.85 + reach], [9.85 - reach, 4.85 - reach])
    for axis in np.flatnonzero(rng.random(2) < 0.6):
        side = rng.choice([-1.0, 1.0])
        pos[axis] = side * (ref.ARENA_HALF[axis] - reach - rng.uniform(0.003, 0.6))
    return pos


def _to_jax_state(template, agg, cylinders, gate_lo, gate_hi, fail_tick, time):
    layout = template.layout.replace(
        cylinders=np.asarray(cylinders, np.float32),
        gate_lo=np.asarray(gate_lo, np.float32),
        gate_hi=np.asarray(gate_hi, np.float32),
    )
    return template.replace(
        payload_pos=np.asarray(agg["payload_pos"], np.float32),
        payload_angle=np.asarray(agg["payload_angle"], np.float32),
        robot_pos=np.asarray(agg["robot_pos"], np.float32),
        robot_heading=np.asarray(agg["robot_heading"], np.float32),
        wheel_speed=np.asarray(agg["wheel_speed"], np.float32),
        fail_tick=np.asarray(fail_tick, np.int32),
        time=np.asarray(time, np.int32),
        layout=layout,
    )


def _world_ok(agg, attached, layout, margin=0.003):
    """The aggregate and every detached robot are clear of everything by `margin`."""
    if ref.clearance(agg["payload_pos"], agg["robot_pos"], attached, layout) < margin:
        return False
    for j in np.flatnonzero(~attached):
        p = agg["robot_pos"][j]
        for axis in range(2):
            if ref.ARENA_HALF[axis] - abs(p[axis]) - ref.ROBOT_RADIUS < margin:
                return False
        for c in layout["cylinders"]:
            if np.linalg.norm(p - c) - ref.ROBOT_RADIUS - ref.CYLINDER_RADIUS < margin:
                return False
        for k in np.flatnonzero(attached):
            if np.linalg.norm(p - agg["robot_pos"][k]) - 2 * ref.ROBOT_RADIUS < margin:
                return False
    return True


def test_states_near_walls_cylinders_and_a_failed_robot(env8):
    env, params, probe = env8
    rng = np.random.default_rng(1)
    template = _template(env, params)
    states, actions = [], []
    no_gate = np.zeros((2, 2))
    while len(states) < 48:
        agg = _aggregate(rng, env.num_robots, _near_wall_payload(rng))
        cylinders = []
        for _ in range(2):
            # Next to the aggregate, 3 mm to 1.5 m beyond the robots' ring.
            phi = rng.uniform(-np.pi, np.pi)
            dist = ref.RING_RADIUS + ref.ROBOT_RADIUS + ref.CYLINDER_RADIUS + rng.uniform(0.0, 1.5)
            cylinders.append(agg["payload_pos"] + dist * np.array([np.cos(phi), np.sin(phi)]))
        fail_tick = np.full(env.num_robots, np.iinfo(np.int32).max)
        time = 7
        if rng.random() < 0.5:
            # Robot 0 failed earlier and stands 3 mm to 0.5 m off the aggregate.
            fail_tick[0] = 3
            phi = rng.uniform(-np.pi, np.pi)
            dist = ref.RING_RADIUS + 2 * ref.ROBOT_RADIUS + rng.uniform(0.003, 0.5)
            agg["robot_pos"][0] = agg["payload_pos"] + dist * np.array([np.cos(phi), np.sin(phi)])
        attached = time < fail_tick
        layout = {"cylinders": np.array(cylinders), "gate_lo": no_gate, "gate_hi": no_gate}
        if not _world_ok(agg, attached, layout):
            continue
        states.append(_to_jax_state(template, agg, cylinders, no_gate, no_gate, fail_tick, time))
        actions.append(rng.uniform(-1.5, 1.5, (env.num_robots, 2)))
    states = _stack(states)
    actions = np.asarray(actions, np.float32)
    moved, readings = probe(states, jnp.asarray(actions))
    kinds = _compare(env, params, states, actions, moved, readings, require_moves=24)
    assert np.sum(kinds == ref.WALL) > 100
    assert np.sum(kinds == ref.CYLINDER) > 100
    assert np.sum(kinds == ref.ROBOT) > 50
    assert not np.any(kinds == ref.PAYLOAD)  # outside the zeroed cone no ray reaches the payload
    # The failed robot reads nothing and did not move.
    failed = np.asarray(states.fail_tick[:, 0]) <= np.asarray(states.time)
    assert failed.sum() > 5
    np.testing.assert_array_equal(np.asarray(readings)[failed, 0], 0.0)
    np.testing.assert_array_equal(
        np.asarray(moved.robot_pos)[failed, 0], np.asarray(states.robot_pos)[failed, 0]
    )


def test_states_next_to_gate_pieces():
    env = CollectiveTransport(num_robots=4, obstacles="gate")
    params = env.default_params.replace(max_wheel_delta=1.0)
    probe = _make_probe(env, params)
    rng = np.random.default_rng(2)
    template = _template(env, params)
    states, actions = [], []
    reach = ref.RING_RADIUS + ref.ROBOT_RADIUS
    half = ref.ARENA_HALF[1]
    while len(states) < 32:
        payload = rng.uniform([-8.0, -4.85 + reach], [8.0, 4.85 - reach])
        agg = _aggregate(rng, env.num_robots, payload)
        side = rng.choice([-1.0, 1.0])
        gate_x = payload[0] + side * (reach + 0.25 + rng.uniform(0.003, 1.2))
        opening = rng.uniform(1.5, 4.0)
        centre = np.clip(payload[1] + rng.uniform(-1.5, 1.5), -half + opening / 2, half - opening / 2)
        gap_lo, gap_hi = centre - opening / 2, centre + opening / 2
        gate_lo = np.array([[gate_x - 0.25, -half], [gate_x - 0.25, gap_hi]])
        gate_hi = np.array([[gate_x + 0.25, gap_lo], [gate_x + 0.25, half]])
        layout = {"cylinders": np.zeros((0, 2)), "gate_lo": gate_lo, "gate_hi": gate_hi}
        attached = np.ones(env.num_robots, bool)
        if not _world_ok(agg, attached, layout):
            continue
        fail_tick = np.full(env.num_robots, np.iinfo(np.int32).max)
        states.append(_to_jax_state(template, agg, np.zeros((0, 2)), gate_lo, gate_hi, fail_tick, 0))
        actions.append(rng.uniform(-1.5, 1.5, (env.num_robots, 2)))
    states = _stack(states)
    actions = np.asarray(actions, np.float32)
    moved, readings = probe(states, jnp.asarray(actions))
    kinds = _compare(env, params, states, actions, moved, readings, require_moves=16)
    assert np.sum(kinds == ref.GATE) > 100


def test_payload_twist_matches_normal_equations():
    """The 3x3 solve itself, on random grips, including one or two released robots."""
    rng = np.random.default_rng(4)
    num = 6
    twist = jax.jit(dynamics.payload_twist)
    for case in range(20):
        angle = rng.uniform(-np.pi, np.pi)
        ring = angle + 2 * np.pi * np.arange(num) / num
        offsets = 0.6 * np.stack([np.cos(ring), np.sin(ring)], -1)
        heading = rng.uniform(-np.pi, np.pi, num)
        forward = rng.uniform(-0.1, 0.1, num)
        attached = np.ones(num, bool)
        attached[rng.choice(num, case % 3, replace=False)] = False
        slip = float(rng.choice([1.0, 10.0, 100.0]))
        want = ref.payload_twist(offsets, heading, forward, attached, slip)
        got = twist(
            jnp.asarray(offsets, jnp.float32),
            jnp.asarray(heading, jnp.float32),
            jnp.asarray(forward, jnp.float32),
            jnp.asarray(attached),
            slip,
        )
        np.testing.assert_allclose(np.asarray(got), want, atol=2e-5, err_msg=f"case {case}")
