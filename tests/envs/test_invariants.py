"""Invariants over long batched rollouts: nothing interpenetrates, everything stays in bounds.

Half of the environments drive at random with a large wheel change (the aggregate spins, reverses
and rams obstacles), half follow the scripted controller (it slides along what it meets).
"""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.envs import CollectiveTransport
from jaxswarm.envs.scripted import scripted_action

NUM_ENVS = 16
NUM_TICKS = 1500
PENETRATION_TOLERANCE = 1e-4  # metres


def _rollout(env, params):
    """-> per-tick extremes over the batch (a dict of (NUM_TICKS,) arrays) and the last carry."""

    def one(key, scripted):
        key_reset, key_run = jax.random.split(key)
        obs, state = env.reset(key_reset, params)

        def body(carry, key):
            obs, state = carry
            key_action, key_step = jax.random.split(key)
            noise = (
                jax.random.uniform(key_action, (env.num_robots, 2), minval=-1.0, maxval=1.0)
                * params.max_wheel_delta
            )
            action = jnp.where(scripted, scripted_action(obs, params.max_wheel_delta), noise)
            before = state.payload_pos
            obs, state, reward, terminated, truncated, info = env.step(
                key_step, state, action, params
            )
            readings = jnp.concatenate([obs[:, 7:], info.final_obs[:, 7:]])
            stats = {
                "penetration": env.penetration(state),
                "max_wheel": jnp.max(jnp.abs(state.wheel_speed)),
                "min_reading": jnp.min(readings),
                "max_reading": jnp.max(readings),
                "min_reward": jnp.min(reward),
                "max_reward": jnp.max(reward),
                "finite": jnp.all(
                    jnp.array(
                        [jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves((obs, state, reward))]
                    )
                ),
                "done": terminated | truncated,
                "moved": jnp.linalg.norm(info.payload_pos - before),
            }
            return (obs, state), stats

        return jax.lax.scan(body, (obs, state), jax.random.split(key_run, NUM_TICKS))

    scripted = jnp.arange(NUM_ENVS) % 2 == 0
    return jax.vmap(one)(jax.random.split(jax.random.key(0), NUM_ENVS), scripted)


@pytest.fixture(scope="module", params=["2", "4", "gate"])
def rollout(request):
    obstacles = request.param
    env = CollectiveTransport(num_robots=4, obstacles=obstacles)
    params = env.default_params.replace(max_wheel_delta=1.0)
    if obstacles == "gate":
        params = params.replace(gate_opening=4.0)
    (last_obs, last_state), stats = jax.jit(lambda: _rollout(env, params))()
    return env, params, last_obs, last_state, jax.tree.map(np.asarray, stats)


def test_nothing_interpenetrates(rollout):
    *_, stats = rollout
    assert stats["penetration"].max() <= PENETRATION_TOLERANCE, stats["penetration"].max()


def test_wheel_speeds_within_bounds(rollout):
    _, params, *_, stats = rollout
    assert stats["max_wheel"].max() <= params.max_wheel_speed + 1e-6
    assert stats["max_wheel"].max() > 0.9 * params.max_wheel_speed  # the rollout does drive


def test_readings_in_unit_interval(rollout):
    *_, stats = rollout
    assert stats["min_reading"].min() >= 0.0
    assert stats["max_reading"].max() <= 1.0
    assert stats["max_reading"].max() > 0.05  # something was seen


def test_paper_reward_within_bounds(rollout):
    """-2 + cos - mean proximity, with cos in [-1, 1] and the mean in [0, 1]."""
    *_, stats = rollout
    assert stats["min_reward"].min() >= -4.0 - 1e-5
    assert stats["max_reward"].max() <= -1.0 + 1e-5


def test_all_finite(rollout):
    _, _, last_obs, last_state, stats = rollout
    assert stats["finite"].all()
    chex.assert_tree_all_finite((last_obs, last_state))


def test_the_rollouts_go_places(rollout):
    """Guards the invariants above against a rollout that stands still."""
    *_, stats = rollout
    path = stats["moved"].sum(axis=1)  # metres travelled by each environment's payload
    assert np.all(path[0::2] > 2.0)  # scripted (it can get stuck on a cylinder)
    assert np.all(path[1::2] > 0.5)  # random
