"""The JAX step against the float64 NumPy reference of `reference.py`, state by state."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.envs import CollectiveTransport, EnvState, Layout, dynamics
from tests.envs import reference as ref

POS_ATOL = 1e-5  # metres
ANGLE_ATOL = 1e-5  # radians
READING_ATOL = 1e-4
CLEAR = 1e-4  # metres of clearance under which the JAX step may have resolved a contact
BATCH = 16  # every batched step of a module has this size, so that it compiles once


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


def _make_step(env, params):
    """Jitted step vmapped over states, actions and keys; params closed over."""
    return jax.jit(jax.vmap(lambda key, state, action: env.step(key, state, action, params)))


def _compare(params, states, actions, out, require_moves=1):
    """Checks a batch of steps against the reference; returns the hit kinds of its rays.

    `out` is the step's output; no episode may end in it, so its state is the moved one.
    """
    _, next_states, rewards, terminated, truncated, info = out
    assert not np.any(terminated) and not np.any(truncated)
    rp = _ref_params(params)
    goal = np.asarray(params.goal, np.float64)
    kinds_seen = []
    num_moves = 0
    for b in range(actions.shape[0]):
        state, layout = _np_state(states, b)
        got, got_layout = _np_state(next_states, b)
        # Readings: of the state reached, in the final observation and the team view.
        want_readings, kinds = ref.readings(got, got_layout, float(params.proximity_range))
        kinds_seen.append(kinds)
        got_readings = np.asarray(info.final_obs[b])[:, 7:]
        np.testing.assert_allclose(
            got_readings,
            want_readings,
            atol=READING_ATOL,
            rtol=1e-4,
            err_msg=f"readings of state {b}",
        )
        np.testing.assert_allclose(
            np.asarray(info.final_team.broadcast[b]),
            np.where(got["attached"], want_readings.mean(-1), 0.0),
            atol=READING_ATOL,
        )
        want_reward = ref.paper_reward(
            state["payload_pos"], got["payload_pos"], want_readings, goal
        )
        np.testing.assert_allclose(np.asarray(rewards[b]), want_reward, atol=1e-4)
        # Motion.
        want = ref.move(state, np.asarray(actions[b], np.float64), rp)
        np.testing.assert_allclose(got["wheel_speed"], want["wheel_speed"], atol=1e-5)
        np.testing.assert_allclose(
            ref.wrap(got["robot_heading"] - want["robot_heading"]), 0.0, atol=ANGLE_ATOL
        )
        gap = ref.clearance(want["payload_pos"], want["robot_pos"], state["attached"], layout)
        if gap > CLEAR:
            num_moves += 1
            np.testing.assert_allclose(
                got["payload_pos"],
                want["payload_pos"],
                atol=POS_ATOL,
                rtol=0,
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
    return env, params, _make_step(env, params)


def _template(env, num_cylinders=2):
    """A state to overwrite, built without JAX (eager JAX would compile every primitive)."""
    n = env.num_robots
    zeros = lambda *shape: np.zeros(shape, np.float32)
    layout = Layout(cylinders=zeros(num_cylinders, 2), gate_lo=zeros(2, 2), gate_hi=zeros(2, 2))
    return EnvState(
        payload_pos=zeros(2),
        payload_angle=zeros(),
        robot_pos=zeros(n, 2),
        robot_heading=zeros(n),
        wheel_speed=zeros(n, 2),
        fail_tick=np.full(n, np.iinfo(np.int32).max, np.int32),
        layout=layout,
        time=np.zeros((), np.int32),
    )


def test_rollout_matches_reference(env8):
    """40 ticks of 3 episodes from their reset, random wheels and random wheel changes."""
    env, params, step = env8
    num_envs, num_ticks = BATCH, 5
    rng = np.random.default_rng(0)
    # Reset states from the step's own auto-reset (a truncating step), to compile nothing else.
    template = _stack([_template(env).replace(time=np.int32(params.max_steps - 1))] * num_envs)
    zero = jnp.zeros((num_envs, env.num_robots, 2))
    states = step(jax.random.split(jax.random.key(3), num_envs), template, zero)[1]
    assert np.all(np.asarray(states.time) == 0)
    wheels = rng.uniform(-10, 10, (num_envs, env.num_robots, 2)).astype(np.float32)
    states = states.replace(wheel_speed=jnp.asarray(wheels))
    keys = jax.random.split(jax.random.key(4), num_envs)
    kinds = []
    for _ in range(num_ticks):
        actions = rng.uniform(-1.5, 1.5, (num_envs, env.num_robots, 2)).astype(np.float32)
        out = step(keys, states, jnp.asarray(actions))
        kinds.append(_compare(params, states, actions, out, require_moves=1))
        states = out[1]
    assert np.sum(np.concatenate(kinds) == ref.WALL) > 100


def _step_in_batches(step, params, states, actions, seed):
    """Steps a list of constructed states BATCH at a time and checks them; -> (kinds, before,
    after, readings after), the last three stacked over all states."""
    assert len(states) % BATCH == 0
    kinds, before, after, readings = [], [], [], []
    for start in range(0, len(states), BATCH):
        batch = _stack(states[start : start + BATCH])
        batch_actions = np.asarray(actions[start : start + BATCH], np.float32)
        keys = jax.random.split(jax.random.key(seed + start), BATCH)
        out = step(keys, batch, jnp.asarray(batch_actions))
        kinds.append(_compare(params, batch, batch_actions, out, require_moves=BATCH // 4))
        before.append(batch)
        after.append(out[1])
        readings.append(np.asarray(out[5].final_obs)[:, :, 7:])
    cat = lambda trees: jax.tree.map(lambda *xs: np.concatenate(xs), *trees)
    return np.concatenate(kinds), cat(before), cat(after), np.concatenate(readings)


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
    """The aggregate and every detached robot are clear of everything by `margin`.

    The payload also stays 2.2 m from the default goal, so that no episode ends.
    """
    if np.linalg.norm(agg["payload_pos"] - np.array([4.5, 0.0])) < 2.2:
        return False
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
    env, params, step = env8
    rng = np.random.default_rng(1)
    template = _template(env)
    states, actions = [], []
    no_gate = np.zeros((2, 2))
    while len(states) < 2 * BATCH:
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
    kinds, states, moved, readings = _step_in_batches(step, params, states, actions, seed=5)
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
    step = _make_step(env, params)
    rng = np.random.default_rng(2)
    template = _template(env, num_cylinders=0)
    states, actions = [], []
    reach = ref.RING_RADIUS + ref.ROBOT_RADIUS
    half = ref.ARENA_HALF[1]
    while len(states) < BATCH:
        payload = rng.uniform([-8.0, -4.85 + reach], [8.0, 4.85 - reach])
        agg = _aggregate(rng, env.num_robots, payload)
        side = rng.choice([-1.0, 1.0])
        gate_x = payload[0] + side * (reach + 0.25 + rng.uniform(0.003, 1.2))
        opening = rng.uniform(1.5, 4.0)
        centre = np.clip(
            payload[1] + rng.uniform(-1.5, 1.5), -half + opening / 2, half - opening / 2
        )
        gap_lo, gap_hi = centre - opening / 2, centre + opening / 2
        gate_lo = np.array([[gate_x - 0.25, -half], [gate_x - 0.25, gap_hi]])
        gate_hi = np.array([[gate_x + 0.25, gap_lo], [gate_x + 0.25, half]])
        layout = {"cylinders": np.zeros((0, 2)), "gate_lo": gate_lo, "gate_hi": gate_hi}
        attached = np.ones(env.num_robots, bool)
        if not _world_ok(agg, attached, layout):
            continue
        fail_tick = np.full(env.num_robots, np.iinfo(np.int32).max)
        states.append(
            _to_jax_state(template, agg, np.zeros((0, 2)), gate_lo, gate_hi, fail_tick, 0)
        )
        actions.append(rng.uniform(-1.5, 1.5, (env.num_robots, 2)))
    kinds, _, _, _ = _step_in_batches(step, params, states, actions, seed=6)
    assert np.sum(kinds == ref.GATE) > 50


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
