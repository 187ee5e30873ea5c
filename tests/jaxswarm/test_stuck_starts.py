"""Stuck starts: truncated states kept in a ring, new episodes begun in them, never by default."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm import stuck_starts
from jaxswarm.config import fast_config
from jaxswarm.envs import CollectiveTransport
from jaxswarm.envs.layouts import NEVER
from jaxswarm.train import make_train
from tests.jaxswarm.test_train import tiny


@pytest.fixture(scope="module")
def env():
    return CollectiveTransport(num_robots=4, obstacles="4")


def _driven(env, params, ticks, key=0):
    """A state `ticks` on from the reset of `key`, every robot at full speed ahead."""
    _, state = env.reset(jax.random.key(key), params)
    full_speed = jnp.full((env.num_robots, 2), params.max_wheel_delta)
    step = jax.jit(lambda s: env.step_no_reset(s, full_speed, params)[1])
    for _ in range(ticks):
        state = step(state)
    return state


def test_an_episode_from_a_state_keeps_its_pose_and_failures_with_its_clock_at_zero(env):
    params = env.default_params.replace(
        failures=True, failure_probability=1.0, failure_max_tick=6, stall_limit=50
    )
    state = _driven(env, params, 8)
    assert 0 < int(jnp.sum(~env.attached(state))) < env.num_robots  # some failed, some not
    obs, started, team = jax.jit(lambda s: env.episode_from(s, params))(state)
    assert int(started.time) == 0 and int(started.stall) == 0
    np.testing.assert_array_equal(np.asarray(started.robot_pos), np.asarray(state.robot_pos))
    np.testing.assert_array_equal(np.asarray(started.wheel_speed), np.asarray(state.wheel_speed))
    # The failed robots stay failed; the others fail as many ticks on as they would have.
    np.testing.assert_array_equal(
        np.asarray(env.attached(started)), np.asarray(env.attached(state))
    )
    # (one that never fails keeps layouts.NEVER)
    expected = jnp.where(state.fail_tick == NEVER, NEVER, state.fail_tick - state.time)
    np.testing.assert_array_equal(np.asarray(started.fail_tick), np.asarray(expected))
    # Observed as any state is (eagerly here, so to the last bits of a compiled program).
    expected_obs, readings = env._observe(started, params)
    np.testing.assert_allclose(np.asarray(obs), np.asarray(expected_obs), atol=1e-6)
    expected_team = env.team_view(started, params, readings)
    np.testing.assert_allclose(team.broadcast, expected_team.broadcast, atol=1e-6)


def _stack(*trees):
    return jax.tree.map(lambda *x: jnp.stack(x), *trees)


def test_draws_start_only_ended_episodes_and_only_once_states_are_kept(env):
    params = env.default_params.replace(stall_limit=50)
    episode_from = lambda state: env.episode_from(state, params)  # noqa: E731
    keys = jax.random.split(jax.random.key(0), 8)
    fresh_states = jax.jit(jax.vmap(lambda k: env.reset(k, params)[1]))(keys)
    fresh = jax.jit(jax.vmap(episode_from))(fresh_states)
    done = jnp.array([True] * 6 + [False] * 2)
    draw = jax.jit(
        lambda key, starts: stuck_starts.draw(key, starts, done, fresh, episode_from, 0.9)
    )
    empty = stuck_starts.init(fresh_states, capacity=8)
    drawn = draw(jax.random.key(1), empty)
    np.testing.assert_array_equal(
        np.asarray(drawn[1].payload_pos), np.asarray(fresh[1].payload_pos)
    )

    stuck = _driven(env, params, 30, key=100)
    kept = stuck_starts.remember(empty, _stack(stuck, stuck), jnp.array([True, False]))
    assert int(kept.kept.size) == 1
    _, state, _ = draw(jax.random.key(1), kept)
    started = [np.array_equal(p, stuck.payload_pos) for p in np.asarray(state.payload_pos)]
    assert sum(started) >= 3  # 0.9 of the 6 ended; for this key 5
    assert not any(started[6:])  # the running episodes are left alone
    for i, s in enumerate(started):
        if not s:
            np.testing.assert_array_equal(state.payload_pos[i], fresh[1].payload_pos[i])
    assert state.time.tolist() == [0] * 8


def test_training_starts_new_episodes_in_the_states_the_old_ones_were_cut_short_in():
    # Every episode times out after 8 ticks; four endings of 4 environments in 35 ticks.
    config = tiny("dqn", "ic", num_envs=4, stuck_starts=0.9, **{"env.max_steps": 8})
    trainer = make_train(config)
    carry = jax.jit(lambda k: trainer.run_chunk(trainer.init(k), 35))(jax.random.key(3))
    kept = carry.stuck.kept
    assert int(kept.size) == 16
    kept_layouts = np.asarray(kept.data.layout.cylinders[:16])
    assert np.all(np.asarray(kept.data.time[:16]) == 8)
    # A restarted episode plays on in a kept layout; a fresh draw would not meet one again.
    restarted = [
        any(np.array_equal(c, k) for k in kept_layouts)
        for c in np.asarray(carry.env_state.layout.cylinders)
    ]
    assert sum(restarted) >= 2
    assert carry.env_state.time.tolist() == [3, 3, 3, 3]


def test_not_with_layout_replay():
    # off by default and its range: test_layout_replay.py, with layout replay's
    with pytest.raises(ValueError, match="cannot both be set"):
        fast_config(stuck_starts=0.5, layout_replay=0.5)
