"""`envs.batch.step`, which draws new episodes only where one ended, against `vmap(env.step)`.

Integers and flags (time, failure ticks, terminated, truncated) agree exactly. Floats agree to
within ATOL: the two programs are compiled apart, and XLA may round a vectorised sine or
arctangent of a fresh episode differently in the last bit from the one of a smaller batch.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.envs import CollectiveTransport, batch, transport
from jaxswarm.envs import geometry as geo

NUM_ENVS = 16
MAX_RESETS = 4
ATOL = 1e-5


@pytest.fixture(scope="module")
def env():
    return CollectiveTransport(num_robots=4, obstacles="gate")


@pytest.fixture(scope="module")
def params(env):
    return env.default_params.replace(max_steps=12, failures=True, failure_max_tick=8)


@pytest.fixture(scope="module")
def steppers(env, params):
    dense = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None)))
    sparse = jax.jit(lambda k, s, a: batch.step(env, k, s, a, params, max_resets=MAX_RESETS))
    return lambda k, s, a: dense(k, s, a, params), sparse


def assert_same_step(dense_out, sparse_out):
    for a, b in zip(jax.tree.leaves(dense_out), jax.tree.leaves(sparse_out), strict=True):
        if jnp.issubdtype(a.dtype, jnp.floating):
            np.testing.assert_allclose(a, b, rtol=0, atol=ATOL)
        else:
            np.testing.assert_array_equal(a, b)


def one_tick(env, params, num_ending):
    """(keys, state, action) of a tick on which the first `num_ending` environments reach the
    time limit."""
    _, state = batch.reset(env, jax.random.split(jax.random.key(0), NUM_ENVS), params)
    state = state.replace(time=state.time.at[:num_ending].set(params.max_steps - 1))
    keys = jax.random.split(jax.random.key(1), NUM_ENVS)
    return keys, state, jnp.full((NUM_ENVS, env.num_robots, 2), 0.05)


@pytest.mark.parametrize("num_ending", [0, 3, MAX_RESETS, MAX_RESETS + 1, NUM_ENVS])
def test_one_step_matches_vmap(env, params, steppers, num_ending):
    """Sparse (at most MAX_RESETS endings) and the dense fallback (more) both match."""
    dense, sparse = steppers
    keys, state, action = one_tick(env, params, num_ending)
    dense_out, sparse_out = dense(keys, state, action), sparse(keys, state, action)
    assert int(jnp.sum(dense_out[4])) == num_ending
    # The ended environments start new episodes: time 0, a fresh layout from their own key.
    ended = np.arange(NUM_ENVS) < num_ending
    np.testing.assert_array_equal(np.asarray(sparse_out[1].time) == 0, ended)
    assert_same_step(dense_out, sparse_out)


@pytest.mark.parametrize("num_ending", [0, 1, NUM_ENVS])
def test_a_batch_within_max_resets_draws_densely_on_ticks_that_end(
    env, params, steppers, num_ending
):
    """max_resets >= B (the training loop's one environment, say): no sparse gather, and the
    dense draw skipped on ticks where nothing ends; the same step either way."""
    dense, _ = steppers
    whole = jax.jit(lambda k, s, a: batch.step(env, k, s, a, params, max_resets=NUM_ENVS))
    keys, state, action = one_tick(env, params, num_ending)
    out = whole(keys, state, action)
    np.testing.assert_array_equal(np.asarray(out[1].time) == 0, np.arange(NUM_ENVS) < num_ending)
    assert_same_step(dense(keys, state, action), out)


def test_rollout_matches_vmap(env, params, steppers):
    """Episodes of 12 ticks with failures: endings come one at a time and, every 12 ticks,
    eight at once (the dense fallback); 40 ticks of either stepper reach the same states."""
    dense, sparse = steppers
    _, state = batch.reset(env, jax.random.split(jax.random.key(2), NUM_ENVS), params)
    # Half the environments ten ticks apart, the other half in step: they end together.
    index = jnp.arange(NUM_ENVS, dtype=jnp.int32)
    state = state.replace(time=jnp.where(index < NUM_ENVS // 2, index, 0))
    state_d = state_s = state
    endings = []
    for tick in range(40):
        key_act, key_step = jax.random.split(jax.random.key(100 + tick))
        action = jax.random.uniform(key_act, (NUM_ENVS, env.num_robots, 2), minval=-1, maxval=1)
        keys = jax.random.split(key_step, NUM_ENVS)
        dense_out, sparse_out = dense(keys, state_d, action), sparse(keys, state_s, action)
        assert_same_step(dense_out, sparse_out)
        state_d, state_s = dense_out[1], sparse_out[1]
        endings.append(int(jnp.sum(dense_out[3] | dense_out[4])))
    assert 0 < min(e for e in endings if e) <= MAX_RESETS < max(endings)


def test_max_resets_must_be_positive(env, params):
    assert batch.resolve_max_resets(4096, None) == 128
    assert batch.resolve_max_resets(1, None) == 1
    action = jnp.zeros((2, env.num_robots, 2))
    with pytest.raises(ValueError, match="max_resets=0"):  # refused before anything runs
        batch.step(env, None, None, action, params, max_resets=0)


def test_select_rows_takes_each_row_from_the_side_its_flag_names():
    mask = jnp.array([True, False, True])
    new = {"scalar": jnp.arange(3.0), "matrix": jnp.ones((3, 2, 2))}
    old = {"scalar": -jnp.arange(3.0), "matrix": jnp.zeros((3, 2, 2))}
    chosen = batch.select_rows(mask, new, old)
    np.testing.assert_array_equal(chosen["scalar"], [0.0, -1.0, 2.0])
    np.testing.assert_array_equal(chosen["matrix"][:, 0, 0], [1.0, 0.0, 1.0])
    np.testing.assert_array_equal(chosen["matrix"].reshape(3, 4).min(1), [1.0, 0.0, 1.0])


def _driven_at_the_right_wall(env, params, num_touching, gap=0.004):
    """NUM_ENVS environments driving at full speed in +x; the first `num_touching` start `gap`
    metres from the right wall, so this tick's 1 cm of travel runs into it."""
    _, state = batch.reset(env, jax.random.split(jax.random.key(3), NUM_ENVS), params)
    at_wall = jnp.arange(NUM_ENVS) < num_touching
    right = 9.85 - geo.AGGREGATE_RADIUS - gap
    target = jnp.where(at_wall[:, None], jnp.array([right, 0.5]), jnp.array([-6.0, 0.5]))
    ring = env.ring_angle  # payload angle 0: robot 0 is the rightmost body
    grips = geo.RING_RADIUS * jnp.stack([jnp.cos(ring), jnp.sin(ring)], axis=-1)
    return state.replace(
        payload_pos=target,
        payload_angle=jnp.zeros_like(state.payload_angle),
        robot_pos=target[:, None] + grips,
        robot_heading=jnp.zeros_like(state.robot_heading),
        wheel_speed=jnp.full_like(state.wheel_speed, params.max_wheel_speed),
    )


@pytest.mark.parametrize("num_touching", [0, 2, 3, NUM_ENVS])
def test_contacts_solved_sparsely_match_vmap(num_touching):
    """Up to max_contacts environments that run into a wall are moved again with the solver;
    more than that, every environment is (the dense fallback). Both match `vmap(env.step)`."""
    env = CollectiveTransport(num_robots=4, obstacles="0")
    params = env.default_params
    state = _driven_at_the_right_wall(env, params, num_touching)
    action = jnp.zeros((NUM_ENVS, env.num_robots, 2))
    keys = jax.random.split(jax.random.key(4), NUM_ENVS)
    dense = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None)))(keys, state, action, params)
    sparse = jax.jit(lambda k, s, a: batch.step(env, k, s, a, params, max_contacts=3))(
        keys, state, action
    )
    assert_same_step(dense, sparse)
    # The wall stopped the first ones (without the solver they would overlap it by 6 mm) and
    # nothing else; the others moved the full centimetre.
    travelled = np.asarray(sparse[1].payload_pos[:, 0] - state.payload_pos[:, 0])
    touching = np.arange(NUM_ENVS) < num_touching
    np.testing.assert_allclose(travelled[touching], 0.004, atol=1e-5)
    np.testing.assert_allclose(travelled[~touching], 0.01, atol=1e-5)
    penetration = jax.vmap(env.penetration)(sparse[1])
    assert float(jnp.max(penetration)) <= 1e-5


def test_near_contact_counts_clearances_under_its_margin():
    """An aggregate closer to the wall than CONTACT_MARGIN counts as touching, so a pose rounded
    differently in the two passes cannot slip past the solver; one further away does not."""
    env = CollectiveTransport(num_robots=4, obstacles="0")
    params = env.default_params
    margin = transport.CONTACT_MARGIN
    state = _driven_at_the_right_wall(env, params, NUM_ENVS, gap=0.5 * margin)
    attached = jnp.ones((NUM_ENVS, env.num_robots), bool)
    near = jax.vmap(env.near_contact, in_axes=(0, 0, None))
    assert bool(jnp.all(near(state, attached, params)))
    state = _driven_at_the_right_wall(env, params, NUM_ENVS, gap=2 * margin)
    assert not bool(jnp.any(near(state, attached, params)))
