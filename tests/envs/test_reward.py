"""The "push" reward that the fast preset and every grid cell train with, checked by hand."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.envs import CollectiveTransport, routes
from jaxswarm.envs.transport import STALL_STEP

NUM_ROBOTS = 4


@pytest.fixture(scope="module")
def free():
    env = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="0")
    # the training loop's step: the state reached is next_state (auto-reset comes after)
    return env, jax.jit(env.step_no_reset)


def _placed(env, centre, headings, wheel_speed):
    """A reset state moved to `centre` with the given robot headings and wheel speeds."""
    _, state = env.reset(jax.random.key(0), env.default_params)
    ring = float(state.payload_angle) + 2 * np.pi * np.arange(NUM_ROBOTS) / NUM_ROBOTS
    centre = np.asarray(centre, np.float32)
    return state.replace(
        payload_pos=centre,
        robot_pos=np.float32(centre + 0.6 * np.stack([np.cos(ring), np.sin(ring)], -1)),
        robot_heading=np.asarray(headings, np.float32),
        wheel_speed=np.full((NUM_ROBOTS, 2), wheel_speed, np.float32),
    )


def _by_hand(params, state, next_state, final_obs, terminated):
    """progress_scale * ((1 - w) * payload progress + w * own wheel travel towards the goal)
    - mean proximity reading - time_penalty, + goal_bonus on arrival."""
    goal = np.asarray(params.goal)
    before, after = np.asarray(state.payload_pos), np.asarray(next_state.payload_pos)
    progress = np.linalg.norm(goal - before) - np.linalg.norm(goal - after)
    to_goal = (goal - before) / np.linalg.norm(goal - before)
    heading = np.asarray(state.robot_heading)
    travel = np.asarray(next_state.wheel_speed).mean(-1) / 100.0 * params.dt  # metres this tick
    own = travel * (np.cos(heading) * to_goal[0] + np.sin(heading) * to_goal[1])
    w = params.push_weight
    proximity = np.asarray(final_obs)[:, 7:].mean(-1)
    reward = params.progress_scale * ((1 - w) * progress + w * own) - proximity
    return reward - params.time_penalty + params.goal_bonus * bool(terminated), proximity, own


def test_push_reward_credits_progress_own_push_proximity_and_time(free):
    env, step = free
    params = env.default_params.replace(
        reward="push", progress_scale=100.0, push_weight=0.3, time_penalty=1.0, goal_bonus=50.0
    )
    # Near the top wall (in sensor range), robots facing different ways, wheels at 6 cm/s.
    state = _placed(env, (-1.0, 3.9), [0.0, 0.6, -0.9, 2.5], 6.0)
    zero = np.zeros((NUM_ROBOTS, 2), np.float32)
    for _ in range(3):
        _, next_state, reward, terminated, _, info = step(state, zero, params)
        assert not bool(terminated)
        want, proximity, own = _by_hand(params, state, next_state, info.final_obs, terminated)
        np.testing.assert_allclose(np.asarray(reward), want, atol=2e-4)
        state = next_state
    assert proximity.max() > 0.005  # the wall is seen: the proximity term is in the sum
    assert own.max() > 0.004 and own.min() < 0  # each robot is credited for its own push


def test_goal_bonus_comes_on_the_arriving_tick_only(free):
    env, step = free
    params = env.default_params.replace(reward="push", time_penalty=1.0, goal_bonus=50.0)
    goal = np.asarray(params.goal)
    # 3 cm outside the goal disc, facing it at full speed (1 cm a tick)
    state = _placed(env, goal - np.array([params.goal_radius + 0.03, 0.0]), np.zeros(4), 10.0)
    zero = np.zeros((NUM_ROBOTS, 2), np.float32)
    rewards, ends = [], []
    for _ in range(6):
        _, next_state, reward, terminated, _, info = step(state, zero, params)
        want, _, _ = _by_hand(params, state, next_state, info.final_obs, terminated)
        np.testing.assert_allclose(np.asarray(reward), want, atol=2e-4)
        rewards.append(float(np.mean(reward)))
        ends.append(bool(terminated))
        if terminated:
            break
        state = next_state
    assert ends[-1] and not any(ends[:-1]) and len(ends) in (3, 4)
    # full-speed progress earns what the time penalty takes: about 0 a tick, then the bonus
    np.testing.assert_allclose(rewards[:-1], 0.0, atol=0.05)
    np.testing.assert_allclose(rewards[-1], 50.0, atol=0.05)


# A gate at x = -2 whose opening spans y in [1.5, 4.85] (the top wall): the lower piece only.
GATE_X, OPENING_LOW = -2.0, 1.5
CLEARANCE = 0.685036758  # geometry.AGGREGATE_RADIUS


def _gate():
    from jaxswarm.envs import layouts

    return layouts.gate_pieces(GATE_X, (OPENING_LOW + 4.85) / 2, 4.85 - OPENING_LOW)


def test_gate_opening_route_credits_sliding_towards_the_opening():
    env = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="gate")
    step = jax.jit(env.step_no_reset)
    straight = env.default_params.replace(reward="push", time_penalty=1.0)
    route = straight.replace(progress_route="gate_opening")
    # Against the wall's left face at y = 0.5, every robot driving up (+y), away from the goal's
    # line but towards the opening.
    state = _placed(env, (GATE_X - 0.25 - CLEARANCE - 0.02, 0.5), np.full(4, np.pi / 2), 6.0)
    gate_lo, gate_hi = _gate()
    state = state.replace(layout=state.layout.replace(gate_lo=gate_lo, gate_hi=gate_hi))
    zero = np.zeros((NUM_ROBOTS, 2), np.float32)
    _, moved, along_straight, *_ = step(state, zero, straight)
    _, moved_again, along_route, *_ = step(state, zero, route)
    np.testing.assert_array_equal(moved.payload_pos, moved_again.payload_pos)  # reward only
    assert float(moved.payload_pos[1]) > 0.5 + 0.004  # it slides up the wall
    assert np.all(np.asarray(along_straight) < -1.0)  # the straight line calls that a loss
    assert np.all(np.asarray(along_route) > -0.8)  # the route calls it progress
    assert np.all(np.asarray(along_route) > np.asarray(along_straight) + 0.3)
    # Without a gate the route is the straight line: the same reward, bit for bit.
    free = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="2")
    _, cylinders = free.reset(jax.random.key(1), straight)
    a = free.step_no_reset(cylinders, zero, straight)[2]
    b = free.step_no_reset(cylinders, zero, route)[2]
    np.testing.assert_array_equal(a, b)


def test_around_obstacles_route_credits_going_round_a_cylinder():
    env = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="2")
    step = jax.jit(env.step_no_reset)
    straight = env.default_params.replace(reward="push", time_penalty=1.0)
    around = straight.replace(progress_route="around_obstacles")
    # Just short of a cylinder on the goal's line, every robot driving up (+y): across the
    # straight line to the goal, but round the cylinder.
    cylinders = np.array([[-2.0, 0.0], [-4.0, 4.0]], np.float32)
    state = _placed(env, (-3.2, 0.2), np.full(4, np.pi / 2), 6.0)
    state = state.replace(layout=state.layout.replace(cylinders=cylinders))
    zero = np.zeros((NUM_ROBOTS, 2), np.float32)
    _, moved, along_straight, *_ = step(state, zero, straight)
    _, moved_again, along_around, *_ = step(state, zero, around)
    np.testing.assert_array_equal(moved.payload_pos, moved_again.payload_pos)  # reward only
    assert float(moved.payload_pos[1]) > 0.2 + 0.004
    assert np.all(np.asarray(along_straight) < -0.95)  # the straight line sees no gain
    assert np.all(np.asarray(along_around) > -0.7)  # the route sees the way round
    # In the open, far from both cylinders, the route is the straight line.
    state = _placed(env, (2.0, -3.0), np.zeros(4), 6.0)
    state = state.replace(layout=state.layout.replace(cylinders=cylinders))
    a = step(state, zero, straight)[2]
    b = step(state, zero, around)[2]
    np.testing.assert_allclose(a, b, atol=1e-5)


def test_shortest_path_route_calls_pushing_into_a_dead_end_a_loss():
    env = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="4")
    step = jax.jit(env.step_no_reset)
    straight = env.default_params.replace(reward="push", time_penalty=1.0)
    shortest = straight.replace(progress_route="shortest_path")
    # In the pocket in front of two cylinders 1.8 m apart (too narrow for the payload), every
    # robot driving at the goal (+x): towards it in a straight line, into a dead end by the
    # route round the pair. The other two cylinders stand far away.
    cylinders = np.array([[-2.0, 0.9], [-2.0, -0.9], [-4.5, 4.0], [-4.5, -4.0]], np.float32)
    reset = _placed(env, (-2.8, 0.1), np.zeros(4), 6.0)
    state = env.with_layout(reset, reset.layout.replace(cylinders=cylinders), shortest)
    zero = np.zeros((NUM_ROBOTS, 2), np.float32)
    _, moved, along_straight, *_ = step(state, zero, straight)
    _, moved_again, along_shortest, *_ = step(state, zero, shortest)
    # with_layout drew the pocket's graph: the reset layout's, kept, would route elsewhere.
    stale = state.replace(route_graph=env.with_layout(reset, reset.layout, shortest).route_graph)
    along_stale = step(stale, zero, shortest)[2]
    drawn_each_tick = step(state.replace(route_graph=None), zero, shortest)[2]
    np.testing.assert_allclose(along_shortest, drawn_each_tick, atol=1e-5)
    assert np.all(np.abs(np.asarray(along_stale) - np.asarray(along_shortest)) > 0.1)
    np.testing.assert_array_equal(moved.payload_pos, moved_again.payload_pos)  # reward only
    assert float(moved.payload_pos[0]) > -2.8 + 0.004  # it still moves into the pocket
    assert np.all(np.asarray(along_straight) > -0.6)  # the straight line pays for it
    assert np.all(np.asarray(along_shortest) < -1.2)  # the route calls it a loss
    # In the open, with the goal in sight, the route is the straight line.
    state = _placed(env, (2.0, -3.0), np.zeros(4), 6.0)
    state = state.replace(layout=state.layout.replace(cylinders=cylinders))
    a = step(state, zero, straight)[2]
    b = step(state, zero, shortest)[2]
    np.testing.assert_allclose(a, b, atol=1e-5)


def test_shortest_path_graph_is_drawn_with_the_layout_and_pays_as_one_drawn_each_tick():
    """The reset draws the layout's visibility graph once (EnvState.route_graph); a tick's
    reward along it is the one that drawing it afresh (route_graph=None) gives."""
    env = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="4")
    shortest = env.default_params.replace(reward="push", progress_route="shortest_path")
    keys = jax.random.split(jax.random.key(5), 8)
    _, states = jax.vmap(env.reset, in_axes=(0, None))(keys, shortest)
    goal = jnp.asarray(shortest.goal, jnp.float32)
    drawn = jax.vmap(lambda c: routes.cylinder_graph(goal, c))(states.layout.cylinders)
    np.testing.assert_array_equal(states.route_graph.corners, drawn.corners)
    np.testing.assert_allclose(states.route_graph.to_goal, drawn.to_goal, rtol=1e-6)
    assert np.isfinite(np.asarray(drawn.to_goal)).any()
    # Other routes draw none, so their states keep the leaves they had.
    assert env.reset(keys[0], env.default_params)[1].route_graph is None

    step = jax.vmap(env.step_no_reset, in_axes=(0, 0, None))
    action = jnp.full((len(keys), NUM_ROBOTS, 2), 0.3)
    cached = step(states, action, shortest)[2]
    fresh = step(states.replace(route_graph=None), action, shortest)[2]
    np.testing.assert_allclose(cached, fresh, atol=1e-4)
    assert np.abs(np.asarray(cached)).max() > 1e-3


def _pressing_and_free(env, step, params):
    """A team driving at the goal (+x) at full speed, settled against a cylinder straight ahead,
    and the same team in the open."""
    cylinders = np.array([[-1.8, 0.0], [-4.5, 4.0]], np.float32)

    def placed(at):
        state = _placed(env, at, np.zeros(4), 10.0)
        return state.replace(layout=state.layout.replace(cylinders=cylinders))

    state = placed((-2.9, 0.0))
    for _ in range(20):  # settle against it
        state = step(state, np.zeros((NUM_ROBOTS, 2), np.float32), params)[1]
    return state, placed((-2.0, -3.0))


def test_moving_and_unless_still_push_credit_pay_nothing_for_pressing_against_a_cylinder():
    env = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="2")
    step = jax.jit(env.step_no_reset)
    commanded = env.default_params.replace(reward="push", time_penalty=1.0)
    moving = commanded.replace(push_credit="moving")
    unless = commanded.replace(push_credit="unless_still")
    zero = np.zeros((NUM_ROBOTS, 2), np.float32)
    state, free = _pressing_and_free(env, step, commanded)
    _, pressed, paid, _, _, info = step(state, zero, commanded)
    _, pressed_again, earned, *_ = step(state, zero, moving)
    np.testing.assert_array_equal(pressed.payload_pos, pressed_again.payload_pos)  # reward only
    moved = float(np.linalg.norm(pressed.payload_pos - state.payload_pos))
    assert moved < STALL_STEP  # held still: full speed is 1 cm a tick
    # commanded: half the reward is the robots' own drive, +0.5 a tick, though nothing moves
    want, _, own = _by_hand(commanded, state, pressed, info.final_obs, False)
    np.testing.assert_allclose(paid, want, atol=2e-4)
    assert np.all(np.asarray(paid) > -0.75)  # the time penalty is 1, proximity up to 0.2
    # moving: the same drive, scaled by the payload's share of full speed
    w = moving.push_weight
    scaled = want - moving.progress_scale * w * own * (1.0 - moved / 0.01)
    np.testing.assert_allclose(earned, scaled, atol=2e-4)
    assert np.all(np.asarray(earned) < -0.9)
    assert np.all(np.asarray(paid) - np.asarray(earned) > 0.45)
    # unless_still: no drive at all while the payload stands still; progress and penalties stay
    unpaid = step(state, zero, unless)[2]
    np.testing.assert_allclose(unpaid, want - unless.progress_scale * w * own, atol=2e-4)
    # In the open at full speed the three agree; unless_still pays the drive in full.
    paid_free = step(free, zero, commanded)[2]
    np.testing.assert_allclose(paid_free, step(free, zero, moving)[2], atol=1e-3)
    np.testing.assert_array_equal(paid_free, step(free, zero, unless)[2])
