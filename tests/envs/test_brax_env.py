"""The brax view of the task: it runs inside brax's wrappers, and each episode gets a new layout."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.envs import EnvParams
from jaxswarm.envs.brax_env import BraxTransport, import_brax, wrap_for_training

_, training = import_brax()
PARAMS = EnvParams(max_wheel_delta=1.0)


@pytest.fixture(scope="module")
def env():
    return BraxTransport(num_robots=3, obstacles="2", params=PARAMS)


def keys(count, seed=0):
    return jax.random.split(jax.random.PRNGKey(seed), count)  # brax's raw (B, 2) keys


def run(wrapped, count, ticks, action):
    state = jax.jit(wrapped.reset)(keys(count))
    first = state
    step = jax.jit(wrapped.step)
    for _ in range(ticks):
        state = step(state, action)
    return first, state


def test_the_observation_is_every_robots_own_and_the_action_moves_every_wheel(env):
    state = env.reset(jax.random.PRNGKey(3))
    obs, inner = env.transport.reset(jax.random.PRNGKey(3), PARAMS)
    assert state.obs.shape == (env.observation_size,) == (3 * 31,)
    np.testing.assert_array_equal(state.obs, obs.reshape(-1))
    # Full action on the left wheels only: each left wheel gains max_wheel_delta this tick.
    action = jnp.tile(jnp.array([1.0, 0.0]), 3)
    stepped = env.step(state, action)
    np.testing.assert_allclose(stepped.pipeline_state.wheel_speed[:, 0], 1.0)
    np.testing.assert_allclose(stepped.pipeline_state.wheel_speed[:, 1], 0.0)
    _, _, reward, _, _, _ = env.transport.step_no_reset(inner, env.wheel_delta(action), PARAMS)
    np.testing.assert_allclose(stepped.reward, jnp.mean(reward), rtol=1e-6)


def test_braxs_own_wrappers_truncate_at_the_episode_length(env):
    wrapped = training.wrap(env, episode_length=3)
    _, state = run(wrapped, 2, 3, jnp.zeros((2, env.action_size)))
    assert state.obs.shape == (2, env.observation_size)
    np.testing.assert_array_equal(state.done, 1.0)
    np.testing.assert_array_equal(state.info["truncation"], 1.0)  # the time limit, not a goal
    np.testing.assert_array_equal(state.info["episode_metrics"]["success"], 0.0)


def test_arriving_is_a_terminal_success_not_a_truncation():
    # A goal disc that covers the arena: the payload arrives on the first tick.
    env = BraxTransport(3, "2", PARAMS.replace(goal_radius=30.0))
    _, state = run(training.wrap(env, episode_length=50), 2, 1, jnp.zeros((2, env.action_size)))
    np.testing.assert_array_equal(state.done, 1.0)
    np.testing.assert_array_equal(state.info["truncation"], 0.0)
    np.testing.assert_array_equal(state.info["episode_metrics"]["success"], 1.0)


def test_each_new_episode_draws_a_new_layout_where_braxs_auto_reset_repeats_one(env):
    action = jnp.zeros((4, env.action_size))
    first, ours = run(wrap_for_training(env, episode_length=2), 4, 3, action)
    brax_first, braxs = run(training.wrap(env, episode_length=2), 4, 3, action)
    np.testing.assert_array_equal(
        braxs.pipeline_state.layout.cylinders, brax_first.pipeline_state.layout.cylinders
    )
    before = first.pipeline_state.layout.cylinders
    moved = jnp.abs(ours.pipeline_state.layout.cylinders - before).max(axis=(1, 2))
    assert np.all(np.asarray(moved) > 0.0), moved
    np.testing.assert_array_equal(ours.info["steps"], 1.0)  # counting the new episode's tick
    np.testing.assert_array_equal(ours.pipeline_state.time, 1)
