"""The scripted baseline reaches the goal in every obstacle-free layout within the time limit."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxswarm.envs import CollectiveTransport
from jaxswarm.envs.scripted import scripted_action

NUM_LAYOUTS = 32


def test_scripted_controller_reaches_goal_in_free_layouts():
    env = CollectiveTransport(num_robots=4, obstacles="0")
    params = env.default_params

    def episode(key):
        key_reset, key_run = jax.random.split(key)
        obs, state = env.reset(key_reset, params)

        def body(carry, key):
            obs, state, success, ended = carry
            action = scripted_action(obs, params.max_wheel_delta)
            obs, state, _, terminated, truncated, _ = env.step(key, state, action, params)
            success = success | (terminated & ~ended)
            return (obs, state, success, ended | terminated | truncated), None

        init = (obs, state, jnp.zeros((), bool), jnp.zeros((), bool))
        (_, _, success, ended), _ = jax.lax.scan(
            body, init, jax.random.split(key_run, params.max_steps)
        )
        return success, ended

    keys = jax.random.split(jax.random.key(42), NUM_LAYOUTS)
    success, ended = map(np.asarray, jax.jit(jax.vmap(episode))(keys))
    assert ended.all()  # every episode ends within the limit, by success or truncation
    assert success.all(), success.mean()  # with nothing in the way it always arrives
