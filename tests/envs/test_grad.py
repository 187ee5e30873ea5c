"""The step is differentiable: gradients through it are finite and informative."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.envs import CollectiveTransport, EnvState, Layout

NUM_ROBOTS = 4


@pytest.fixture(scope="module")
def free_space():
    """The aggregate in the middle of the arena, cylinders far away, wheels rolling."""
    env = CollectiveTransport(num_robots=NUM_ROBOTS, obstacles="2")
    payload, angle = np.array([0.0, 0.0]), 0.4  # at the origin: float32 resolves small moves
    ring = angle + 2 * np.pi * np.arange(NUM_ROBOTS) / NUM_ROBOTS
    f32 = lambda x: np.asarray(x, np.float32)
    state = EnvState(
        payload_pos=f32(payload),
        payload_angle=f32(angle),
        robot_pos=f32(payload + 0.6 * np.stack([np.cos(ring), np.sin(ring)], -1)),
        robot_heading=f32([0.1, -0.3, 0.7, 2.0]),
        wheel_speed=f32([[3.0, 4.0], [5.0, 5.5], [2.0, 1.0], [4.0, 4.0]]),
        fail_tick=np.full(NUM_ROBOTS, np.iinfo(np.int32).max, np.int32),
        layout=Layout(
            cylinders=f32([[5.0, 3.0], [5.0, -3.0]]),
            gate_lo=f32(np.zeros((2, 2))),
            gate_hi=f32(np.zeros((2, 2))),
        ),
        time=np.zeros((), np.int32),
    )
    return env, env.default_params, jax.tree.map(jnp.asarray, state)


def test_grad_of_payload_motion_through_move(free_space):
    env, params, state = free_space

    def objective(action):
        next_state = env._move(state, action, params)[0]
        moved = jnp.sum(next_state.payload_pos - state.payload_pos)
        return jnp.stack([moved, next_state.payload_angle])

    action = jnp.full((NUM_ROBOTS, 2), 0.05)  # inside the clip range, so the clip passes gradients
    # One compiled function: both values and both gradients.
    value_and_grad = jax.jit(jax.vmap(jax.value_and_grad(lambda a, k: objective(a)[k]), (None, 0)))
    values, grads = value_and_grad(action, jnp.arange(2))
    grad, angle_grad = np.asarray(grads)
    value = values[0]
    assert np.isfinite(float(value)) and np.all(np.isfinite(grad))
    assert np.all(np.isfinite(angle_grad)) and np.any(angle_grad != 0.0)
    assert np.all(np.abs(grad).sum(axis=-1) > 1e-6), grad  # every robot's wheels matter
    # One directional derivative by central differences (the motion is linear in the wheels).
    direction = np.random.default_rng(0).uniform(-1.0, 1.0, size=(NUM_ROBOTS, 2))
    eps = 0.04
    plus, _ = value_and_grad(action + jnp.asarray(eps * direction, jnp.float32), jnp.arange(2))
    minus, _ = value_and_grad(action - jnp.asarray(eps * direction, jnp.float32), jnp.arange(2))
    numeric = (float(plus[0]) - float(minus[0])) / (2 * eps)
    np.testing.assert_allclose(np.sum(grad * direction), numeric, rtol=1e-3)


def test_grad_of_readings_is_finite(free_space):
    """The proximity readings (hence the observation and the reward) are differentiable too."""
    env, params, state = free_space
    # A cylinder 1 m from the aggregate, so that some rays read it.
    state = state.replace(
        layout=state.layout.replace(cylinders=jnp.array([[2.2, 0.0], [5.0, -3.0]]))
    )

    def objective(robot_pos):
        return jnp.sum(env.readings(state.replace(robot_pos=robot_pos), params))

    assert float(objective(state.robot_pos)) > 0.0
    grad = np.asarray(jax.jit(jax.grad(objective))(state.robot_pos))
    assert np.all(np.isfinite(grad)), grad
    assert np.any(grad != 0.0)
