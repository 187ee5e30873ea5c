"""The left-right mirror of `mirror_augment`: the world reflected in y = 0 plays out as the
mirror image of the original, observation by observation, so a mirrored transition is a valid one.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm import methods
from jaxswarm.config import strong_config
from jaxswarm.envs import CollectiveTransport, discrete_to_wheel_delta
from jaxswarm.envs.scripted import scripted_action
from jaxswarm.envs.transport import mirror_discrete_action, mirror_observation
from jaxswarm.learners import Transition

NUM_TICKS = 300


def mirrored_world(env, state, params):
    """The state and params of a cylinder layout reflected in the arena's axis y = 0. Robots
    grip the payload in index order counter-clockwise; in the mirror that order runs clockwise,
    so robot i of the reflection is robot -i (mod N) of the original."""
    flip = jnp.array([1.0, -1.0])
    ring = (-np.arange(state.robot_pos.shape[0])) % state.robot_pos.shape[0]
    layout = state.layout.replace(cylinders=state.layout.cylinders * flip)
    twin_params = params.replace(goal=(params.goal[0], -params.goal[1]))
    state = env.with_layout(state, layout, twin_params).replace(
        payload_pos=state.payload_pos * flip,
        payload_angle=-state.payload_angle,
        robot_pos=(state.robot_pos * flip)[ring],
        robot_heading=-state.robot_heading[ring],
        wheel_speed=state.wheel_speed[ring, ::-1],
        fail_tick=state.fail_tick[ring],
    )
    return state, twin_params, ring


def test_the_mirrored_world_sees_and_earns_the_mirror_image():
    env = CollectiveTransport(4, "4")
    params = env.check_params(strong_config(obstacles="4").env)
    obs, state = env.reset(jax.random.key(7), params)
    # a cylinder 2.5 m ahead on the way to the goal, met early
    way = jnp.asarray(params.goal) - state.payload_pos
    ahead = state.payload_pos + 2.5 * way / jnp.linalg.norm(way)
    layout = state.layout.replace(cylinders=state.layout.cylinders.at[0].set(ahead))
    state = env.with_layout(state, layout, params)
    twin, twin_params, ring = mirrored_world(env, state, params)

    def body(carry, _):
        state, twin, obs = carry
        action = scripted_action(obs, params.max_wheel_delta)  # drives into what it meets
        obs, state, reward, *_ = env.step_no_reset(state, action, params)
        twin_obs, twin, twin_reward, *_ = env.step_no_reset(twin, action[ring, ::-1], twin_params)
        return (state, twin, obs), (obs, twin_obs[ring], reward, twin_reward[ring])

    _, (seen, twin_seen, earned, twin_earned) = jax.lax.scan(
        body, (state, twin, obs), None, NUM_TICKS
    )
    assert float(jnp.max(seen[..., 7:])) > 0.5  # the rays saw an obstacle up close
    # Float rounding (about 1e-6 m in positions) reaches the readings through the ARGoS
    # response's steep flank near contact: a few of them differ by up to 2e-3.
    np.testing.assert_allclose(twin_seen, mirror_observation(seen), atol=5e-3)
    np.testing.assert_allclose(twin_earned, earned, atol=1e-3)


def test_the_mirror_swaps_the_wheels_and_undoes_itself():
    action = jnp.arange(9)
    np.testing.assert_array_equal(
        discrete_to_wheel_delta(mirror_discrete_action(action), 1.0),
        discrete_to_wheel_delta(action, 1.0)[:, ::-1],
    )
    obs = jax.random.normal(jax.random.key(0), (5, 31))
    np.testing.assert_array_equal(mirror_observation(mirror_observation(obs)), obs)
    gsp_input = jnp.concatenate([obs, jnp.full((5, 1), 0.25)], axis=-1)
    np.testing.assert_array_equal(methods.mirror_policy_input("gsp", gsp_input)[:, -1], -0.25)
    with pytest.raises(ValueError, match="'gk' has no mirrored input"):
        methods.mirror_policy_input("gk", gsp_input)


@pytest.mark.parametrize("discrete", [True, False])
def test_mirror_at_random_flips_about_half_and_leaves_the_rest(discrete):
    size = 4000
    keys = jax.random.split(jax.random.key(1), 3)
    obs, next_obs = jax.random.normal(keys[0], (2, size, 31))
    if discrete:
        action = jax.random.randint(keys[1], (size,), 0, 9)
        mirrored_action = mirror_discrete_action(action)
    else:
        action = jax.random.uniform(keys[1], (size, 2))
        mirrored_action = action[:, ::-1]
    batch = Transition(
        obs=obs,
        action=action,
        reward=jax.random.normal(keys[2], (size,)),
        next_obs=next_obs,
        terminated=jnp.arange(size) % 7 == 0,
        num_steps=jnp.full((size,), 3),
    )
    out = methods.mirror_at_random(jax.random.key(2), batch, "ic", discrete)
    flipped = np.asarray(jnp.any(out.obs != obs, axis=-1))
    assert 0.45 < flipped.mean() < 0.55
    np.testing.assert_array_equal(out.obs[flipped], mirror_observation(obs)[flipped])
    np.testing.assert_array_equal(out.next_obs[flipped], mirror_observation(next_obs)[flipped])
    np.testing.assert_array_equal(out.action[flipped], mirrored_action[flipped])
    np.testing.assert_array_equal(out.obs[~flipped], obs[~flipped])
    np.testing.assert_array_equal(out.action[~flipped], action[~flipped])
    for name in ("reward", "terminated", "num_steps"):
        np.testing.assert_array_equal(getattr(out, name), getattr(batch, name))
