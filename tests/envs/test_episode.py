"""Episode ends (termination, truncation, auto-reset) and the random layouts' zones."""

import chex
import jax
import numpy as np
import pytest

from jaxswarm.envs import CollectiveTransport
from tests.envs import reference as ref

NUM_ROBOTS = 4
NUM_RESETS = 500


@pytest.fixture(scope="module")
def free():
    """An obstacle-free environment with its step and reset jitted once (params traced)."""
    env = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="0")
    return env, jax.jit(env.step), jax.jit(env.reset)


def test_terminates_when_payload_enters_goal(free):
    env, step, reset = free
    params = env.default_params
    _, state = reset(jax.random.key(0), params)
    goal = np.asarray(params.goal)
    start = goal - np.array([params.goal_radius + 0.05, 0.0])  # 5 cm outside the goal disc
    ring = float(state.payload_angle) + 2 * np.pi * np.arange(NUM_ROBOTS) / NUM_ROBOTS
    state = state.replace(
        payload_pos=np.float32(start),
        robot_pos=np.float32(start + 0.6 * np.stack([np.cos(ring), np.sin(ring)], -1)),
        robot_heading=np.zeros(NUM_ROBOTS, np.float32),  # facing the goal (+x)
        wheel_speed=np.full((NUM_ROBOTS, 2), params.max_wheel_speed, np.float32),
    )
    action = np.zeros((NUM_ROBOTS, 2), np.float32)
    # Full speed is 0.1 m/s, 1 cm a tick: 5 cm take 5 or 6 ticks (the disc is open).
    for tick in range(1, 20):
        key = jax.random.key(100 + tick)
        obs, next_state, reward, terminated, truncated, info = step(key, state, action, params)
        inside = np.linalg.norm(np.asarray(info.payload_pos) - goal) < params.goal_radius
        assert bool(terminated) == inside, tick
        assert not bool(truncated)
        if terminated:
            break
        np.testing.assert_allclose(
            np.asarray(info.payload_pos) - np.asarray(state.payload_pos), [0.01, 0.0], atol=1e-5
        )
        state = next_state
    assert bool(terminated) and tick in (5, 6), tick
    # The observation and state returned are the next episode's first ones.
    reset_obs, reset_state = reset(key, params)
    chex.assert_trees_all_equal(obs, reset_obs)
    chex.assert_trees_all_equal(next_state, reset_state)
    assert int(next_state.time) == 0
    # The final observation is of the state reached: payload-goal distance under the radius.
    assert not np.allclose(np.asarray(info.final_obs), np.asarray(obs))
    final_distance = np.asarray(info.final_obs)[:, 4] * 15.0
    np.testing.assert_allclose(final_distance, np.linalg.norm(np.asarray(info.payload_pos) - goal))
    assert np.all(final_distance < params.goal_radius)


def test_truncates_exactly_at_max_steps(free):
    env, step, reset = free
    params = env.default_params.replace(max_steps=50)
    _, state = reset(jax.random.key(1), params)
    action = np.zeros((NUM_ROBOTS, 2), np.float32)  # standing still: never reaches the goal
    for tick in range(1, 51):
        key = jax.random.key(tick)
        obs, next_state, _, terminated, truncated, info = step(key, state, action, params)
        assert not bool(terminated)
        assert bool(truncated) == (tick == 50), tick
        if tick < 50:
            assert int(next_state.time) == tick
            state = next_state
    chex.assert_trees_all_equal((obs, next_state), reset(key, params))
    np.testing.assert_array_equal(np.asarray(info.payload_pos), np.asarray(state.payload_pos))


def _reset_many(obstacles, params, num=NUM_RESETS):
    """-> ((obs, state, clearance), (env, run, keys)) of `num` resets; the clearance of each start
    comes from the NumPy reference, not from the environment's own contact code."""
    env = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles=obstacles)
    run = jax.jit(jax.vmap(env.reset, (0, None)))
    keys = jax.random.split(jax.random.key(11), num)
    return _with_clearance(run(keys, params)), (env, run, keys)


def _with_clearance(out):
    obs, state = jax.tree.map(np.asarray, out)
    attached = np.ones(NUM_ROBOTS, bool)
    gaps = []
    for b in range(len(obs)):
        layout = {
            "cylinders": state.layout.cylinders[b],
            "gate_lo": state.layout.gate_lo[b],
            "gate_hi": state.layout.gate_hi[b],
        }
        gaps.append(ref.clearance(state.payload_pos[b], state.robot_pos[b], attached, layout))
    return obs, state, np.array(gaps)


@pytest.fixture(scope="module")
def cylinder_resets():
    env = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="4")
    return _reset_many("4", env.default_params)[0]


@pytest.fixture(scope="module")
def gate_resets():
    env = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="gate")
    return _reset_many("gate", env.default_params)


def _check_start(obs, state, clearance):
    payload = state.payload_pos
    assert np.all(payload[:, 0] >= -9.115) and np.all(payload[:, 0] <= -5.885)
    assert np.all(payload[:, 1] >= -4.115) and np.all(payload[:, 1] <= 4.115)
    # Spread over the zone, not stuck in a corner of it.
    assert np.ptp(payload[:, 0]) > 2.5 and np.ptp(payload[:, 1]) > 7.0
    np.testing.assert_allclose(
        np.linalg.norm(state.robot_pos - payload[:, None], axis=-1), 0.6, atol=1e-5
    )
    assert clearance.min() >= 0.0, clearance.min()
    assert np.all(state.wheel_speed == 0) and np.all(state.time == 0)
    chex.assert_tree_all_finite((obs, state))


def test_cylinder_layouts_in_their_zone_and_clear(cylinder_resets):
    obs, state, clearance = cylinder_resets
    _check_start(obs, state, clearance)
    cylinders = state.layout.cylinders  # (num, 4, 2)
    assert cylinders.shape == (NUM_RESETS, 4, 2)
    assert np.all(cylinders[..., 0] >= -5.0) and np.all(cylinders[..., 0] <= 0.0)
    assert np.all(cylinders[..., 1] >= -4.115) and np.all(cylinders[..., 1] <= 4.115)
    assert np.ptp(cylinders[..., 0]) > 4.0 and np.ptp(cylinders[..., 1]) > 7.0


def test_gate_layouts_in_their_zone_with_the_opening(gate_resets):
    (obs, state, clearance), _ = gate_resets
    _check_start(obs, state, clearance)
    lo, hi = state.layout.gate_lo, state.layout.gate_hi  # (num, 2, 2): bottom and top piece
    centre_x = (lo[..., 0] + hi[..., 0]) / 2
    assert np.all(centre_x >= -5.0) and np.all(centre_x <= 0.0)
    np.testing.assert_allclose(hi[..., 0] - lo[..., 0], 0.5, atol=1e-5)  # 0.5 m thick
    np.testing.assert_allclose(centre_x[:, 0], centre_x[:, 1])
    # The pieces run from the walls to the opening, which lies wholly inside the arena.
    np.testing.assert_allclose(lo[:, 0, 1], -4.85, atol=1e-5)
    np.testing.assert_allclose(hi[:, 1, 1], 4.85, atol=1e-5)
    gap_lo, gap_hi = hi[:, 0, 1], lo[:, 1, 1]
    np.testing.assert_allclose(gap_hi - gap_lo, 4.0, atol=1e-5)
    assert np.all(gap_lo >= -4.85 - 1e-6) and np.all(gap_hi <= 4.85 + 1e-6)
    assert np.ptp(gap_lo) > 4.0  # the opening's position is drawn


def test_full_gate_opening_gives_no_gate_pieces(gate_resets):
    (_, state_default, _), (env, run, keys) = gate_resets
    params = env.default_params.replace(gate_opening=9.7)
    _, state, clearance = _with_clearance(run(keys, params))
    assert np.all(np.any(state.layout.gate_hi <= state.layout.gate_lo, axis=-1))  # both empty
    assert clearance.min() >= 0.0
    # With the default 4 m opening both pieces exist.
    assert np.all(state_default.layout.gate_hi > state_default.layout.gate_lo)


def test_stall_input_counts_the_ticks_the_payload_stands_still():
    from jaxswarm.envs import transport

    env = CollectiveTransport(num_robots=4, obstacles="0")
    plain = env.default_params
    stalling = plain.replace(stall_input=True)
    step = jax.jit(env.step_no_reset, static_argnums=2)
    obs, state = env.reset(jax.random.key(0), stalling)
    assert int(state.stall) == 0 and np.all(np.asarray(obs[:, 4]) == 0.0)
    # Robots facing the payload's centre push against each other: it stands still.
    zero = np.zeros((4, 2), np.float32)
    for _ in range(5):
        obs, state, *_ = step(state, zero + 1.0, stalling)
    assert int(state.stall) == 5
    np.testing.assert_allclose(obs[:, 4], 5 / transport.STALL_TICKS)
    # All facing +x at full speed, it moves about 5 mm a tick and the count starts again.
    state = state.replace(robot_heading=np.zeros(4, np.float32), wheel_speed=zero + 10.0)
    obs, state, *_ = step(state, zero, stalling)
    assert int(state.stall) == 0 and np.all(np.asarray(obs[:, 4]) == 0.0)
    # It saturates at 1 after STALL_TICKS still ticks.
    state = state.replace(stall=np.int32(3 * transport.STALL_TICKS), wheel_speed=zero)
    obs, state, *_ = step(state, zero, stalling)
    np.testing.assert_allclose(obs[:, 4], 1.0)
    # Without it: slot 4 is the payload's distance to the goal / 15 m, and the state has no
    # count (no extra leaf, so checkpoints written without it still restore).
    obs, state = env.reset(jax.random.key(0), plain)
    assert state.stall is None
    distance = np.linalg.norm(np.asarray(plain.goal) - np.asarray(state.payload_pos)) / 15.0
    np.testing.assert_allclose(obs[:, 4], distance, rtol=1e-6)
    _, with_count = env.reset(jax.random.key(0), stalling)
    assert len(jax.tree.leaves(with_count)) == len(jax.tree.leaves(state)) + 1
    # A state reset without the count cannot be observed with it: a clear error.
    with pytest.raises(ValueError, match="stall_input"):
        env.step_no_reset(state, zero, stalling)


def test_stall_limit_truncates_a_training_episode_but_never_a_scored_one():
    from jaxswarm import evaluation

    env = CollectiveTransport(num_robots=4, obstacles="0")
    cut = env.default_params.replace(stall_limit=7, max_steps=40)
    step = jax.jit(env.step_no_reset, static_argnums=2)
    obs, state = env.reset(jax.random.key(0), cut)
    # Robots facing the payload's centre push against each other: it stands still, and the
    # episode is truncated (not terminated) on the 7th still tick, not before.
    push = np.ones((4, 2), np.float32)
    ended = []
    for _ in range(7):
        obs, state, _, terminated, truncated, _ = step(state, push, cut)
        assert not bool(terminated)
        ended.append(bool(truncated))
    assert ended == [False] * 6 + [True]
    # The observation keeps slot 4 as the goal distance: the count is kept, not observed.
    distance = np.linalg.norm(np.asarray(cut.goal) - np.asarray(state.payload_pos)) / 15.0
    np.testing.assert_allclose(obs[:, 4], distance, rtol=1e-6)
    # Without the cut the same ticks run on.
    plain = cut.replace(stall_limit=0)
    _, state = env.reset(jax.random.key(0), plain)
    for _ in range(7):
        _, state, _, _, truncated, _ = step(state, push, plain)
        assert not bool(truncated)
    # A scored episode plays the whole time limit whatever the cut.
    still = lambda obs, team: np.ones((4, 2), np.float32)
    result = evaluation.outcomes(env, cut, still, evaluation.test_keys()[:3])
    assert np.asarray(result.length).tolist() == [40, 40, 40]
    assert int(evaluation.run_episode(env, cut, still, jax.random.key(1)).length) == 40
    with pytest.raises(ValueError, match="stall_limit=-1"):
        env.check_params(cut.replace(stall_limit=-1))


def test_action_repeat_steps_the_same_ticks_and_ends_on_the_tick_that_ends_the_episode():
    from jaxswarm import evaluation

    env = CollectiveTransport(num_robots=4, obstacles="0")
    key = evaluation.test_keys()[0]
    once = env.default_params.replace(
        reward="push", max_wheel_delta=1.0, time_penalty=1.0, max_steps=60
    )
    # Two robots push, two hold: the payload moves (all four pushing face each other).
    action = np.array([[1, 1], [1, 1], [0, 0], [0, 0]], np.float32)
    step = jax.jit(env.step_no_reset, static_argnums=2)
    _, state = env.reset(key, once)
    ticks, rewards = [state], []
    for _ in range(9):
        _, state, reward, *_ = step(state, action, once)
        ticks.append(state)
        rewards.append(np.asarray(reward))
    thrice = once.replace(action_repeat=3)
    _, state = env.reset(key, thrice)
    for k in range(3):
        _, state, reward, terminated, _, _ = step(state, action, thrice)
        assert int(state.time) == 3 * (k + 1) and not bool(terminated)
        np.testing.assert_allclose(state.payload_pos, ticks[3 * (k + 1)].payload_pos, atol=1e-6)
        np.testing.assert_allclose(reward, sum(rewards[3 * k : 3 * k + 3]), rtol=1e-5)
    # A goal reached on tick 8 ends the third step there, with ticks 7 and 8's reward only.
    reached, before = np.asarray(ticks[8].payload_pos), np.asarray(ticks[7].payload_pos)
    radius = 0.5 * float(np.linalg.norm(reached - before))
    goal = {"goal": tuple(map(float, reached)), "goal_radius": radius}
    once, thrice = once.replace(**goal), thrice.replace(**goal)
    _, state = env.reset(key, thrice)
    for _ in range(3):
        _, state, reward, terminated, truncated, _ = step(state, action, thrice)
    assert bool(terminated) and not bool(truncated) and int(state.time) == 8
    np.testing.assert_allclose(state.payload_pos, reached, atol=1e-6)
    by_tick = [np.asarray(step(ticks[t], action, once)[2]) for t in (6, 7)]
    np.testing.assert_allclose(reward, sum(by_tick), rtol=1e-5)
    # Scores count ticks, whatever the repeat.
    policy = lambda obs, team: action
    for params in (once, thrice):
        result = evaluation.outcomes(env, params, policy, key[None])
        assert bool(result.success[0]) and int(result.length[0]) == 8
        episode = evaluation.run_episode(env, params, policy, key)
        assert int(episode.length) == 8 and episode.payload_path.shape == (60, 2)
    with pytest.raises(ValueError, match="action_repeat=0"):
        env.check_params(once.replace(action_repeat=0))
