"""Replay ring buffer: masked contiguous writes, wrap-around, sampling only written slots."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.learners import (
    Transition,
    make_transition,
    replay_add,
    replay_init,
    replay_sample,
)


def _batch(values):
    """Transitions whose obs[0] and reward carry an id, to trace where rows land."""
    values = jnp.asarray(values, jnp.float32)
    batch = make_transition(3, 2, (values.shape[0],))
    return batch.replace(obs=batch.obs.at[:, 0].set(values), reward=values)


def test_init_shapes_and_dtypes():
    state = replay_init(make_transition(3, None), 10)
    assert state.data.obs.shape == (10, 3) and state.data.obs.dtype == jnp.float32
    assert state.data.action.shape == (10,) and state.data.action.dtype == jnp.int32
    assert state.data.terminated.dtype == jnp.bool_
    assert state.data.num_steps.dtype == jnp.int32
    assert int(state.size) == 0 and int(state.insert_pos) == 0
    state = replay_init(make_transition(3, 2), 10)
    assert state.data.action.shape == (10, 2) and state.data.action.dtype == jnp.float32
    with pytest.raises(ValueError, match="capacity"):
        replay_init(make_transition(3, 2), 0)


def test_masked_add_writes_only_masked_rows_in_order():
    state = replay_init(make_transition(3, 2), 8)
    mask = jnp.array([True, False, True, True, False])
    state = replay_add(state, _batch([1, 2, 3, 4, 5]), mask)
    np.testing.assert_array_equal(state.data.reward[:3], [1, 3, 4])
    np.testing.assert_array_equal(state.data.reward[3:], 0)  # untouched
    np.testing.assert_array_equal(state.data.obs[:3, 0], [1, 3, 4])
    assert int(state.size) == 3 and int(state.insert_pos) == 3
    # an all-False mask is a no-op
    same = replay_add(state, _batch([9, 9, 9, 9, 9]), jnp.zeros(5, bool))
    chex.assert_trees_all_equal(same, state)


def test_wrap_around_overwrites_oldest():
    add = jax.jit(replay_add)
    state = replay_init(make_transition(3, 2), 5)
    state = add(state, _batch([1, 2, 3, 4]), jnp.ones(4, bool))
    state = add(state, _batch([5, 6, 7, 8]), jnp.array([True, True, False, True]))
    # slots: 1 2 3 4 | 5 -> slot 4, 6 -> slot 0, 8 -> slot 1
    np.testing.assert_array_equal(state.data.reward, [6, 8, 3, 4, 5])
    assert int(state.size) == 5 and int(state.insert_pos) == 2


def test_add_rejects_batch_larger_than_capacity():
    state = replay_init(make_transition(3, 2), 3)
    with pytest.raises(AssertionError, match="capacity"):
        replay_add(state, _batch([1, 2, 3, 4]), jnp.ones(4, bool))


def test_add_checks_item_shapes():
    state = replay_init(make_transition(3, 2), 8)
    with pytest.raises(AssertionError):
        replay_add(state, make_transition(4, 2, (2,)), jnp.ones(2, bool))


def test_sample_never_returns_unwritten_slots():
    state = replay_init(make_transition(3, 2), 100)
    state = replay_add(state, _batch(jnp.arange(1, 8)), jnp.ones(7, bool))  # ids 1..7
    sample = jax.jit(replay_sample, static_argnums=2)(jax.random.key(0), state, 2000)
    assert sample.reward.shape == (2000,) and sample.obs.shape == (2000, 3)
    ids = np.asarray(sample.reward)
    assert set(ids.tolist()) == set(range(1, 8))  # all written ids, no zero (unwritten) rows
    np.testing.assert_array_equal(np.asarray(sample.obs[:, 0]), ids)  # rows stay consistent


def test_add_and_sample_trace_once():
    chex.clear_trace_counter()
    add = jax.jit(chex.assert_max_traces(replay_add, n=1))
    sample = jax.jit(chex.assert_max_traces(replay_sample, n=1), static_argnums=2)
    state = replay_init(make_transition(3, 2), 16)
    for i in range(6):
        state = add(state, _batch(jnp.full(5, i + 1.0)), jnp.arange(5) % 2 == i % 2)
        out = sample(jax.random.key(i), state, 4)
    assert isinstance(out, Transition)
    assert int(state.size) == 15  # 3 + 2 + 3 + 2 + 3 + 2


def test_add_and_sample_vmap_over_seeds():
    def fill_and_sample(key, values):
        state = replay_init(make_transition(3, 2), 4)
        state = replay_add(state, _batch(values), values > 2)
        return state, replay_sample(key, state, 6)

    values = jnp.array([[1.0, 3.0, 4.0], [5.0, 1.0, 2.0]])
    state, sample = jax.vmap(fill_and_sample)(jax.random.split(jax.random.key(0), 2), values)
    np.testing.assert_array_equal(state.size, [2, 1])
    np.testing.assert_array_equal(state.data.reward[:, :2], [[3, 4], [5, 0]])
    assert sample.obs.shape == (2, 6, 3)
    np.testing.assert_array_equal(sample.reward[1], 5.0)  # seed 1 holds only id 5
    assert set(np.asarray(sample.reward[0]).tolist()) <= {3.0, 4.0}
