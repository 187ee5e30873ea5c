"""n-step window: returns, bootstrap targets and cuts at episode ends and lost grips, by hand."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.learners import make_transition, nstep_transition, window_init, window_push

GAMMA = 0.9


def _tick(t, terminated=(False, False)):
    """Two actors' one-step transitions of tick t: obs[0] = t, next_obs[0] = t + 1, reward 1, 10."""
    batch = make_transition(2, None, (2,))
    return batch.replace(
        obs=batch.obs.at[:, 0].set(float(t)),
        action=jnp.array([t, t], jnp.int32),
        reward=jnp.array([1.0, 10.0]) * (t + 1),
        next_obs=batch.next_obs.at[:, 0].set(float(t + 1)),
        terminated=jnp.array(terminated),
    )


def _push_ticks(n, ticks):
    """Pushes (tick, stored, done, terminated) rows into a fresh n-window; returns emissions."""
    window = window_init(_tick(0), n)
    emitted = []
    for t, stored, done, terminated in ticks:
        window = window_push(window, _tick(t, terminated), jnp.array(stored), jnp.array(done))
        emitted.append(nstep_transition(window, GAMMA))
    return emitted


def test_full_chain_is_the_discounted_sum_with_the_last_next_obs():
    free = ((True, True), (False, False), (False, False))
    emitted = _push_ticks(3, [(t, *free) for t in range(4)])
    # The first two pushes only fill the window: nothing is stored yet.
    for _, mask in emitted[:2]:
        assert not np.any(mask)
    for start, (transition, mask) in zip((0, 1), emitted[2:], strict=True):
        assert np.all(mask)
        rewards = np.array([start + 1, start + 2, start + 3], np.float32)
        expected = rewards @ np.array([1.0, GAMMA, GAMMA**2], np.float32)
        np.testing.assert_allclose(transition.reward, [expected, 10 * expected], rtol=1e-6)
        np.testing.assert_array_equal(transition.num_steps, [3, 3])
        np.testing.assert_array_equal(transition.obs[:, 0], [start, start])
        np.testing.assert_array_equal(transition.action, [start, start])
        np.testing.assert_array_equal(transition.next_obs[:, 0], [start + 3, start + 3])
        assert not np.any(transition.terminated)


def test_chain_stops_at_termination_truncation_and_a_lost_grip():
    ticks = [
        # tick 0: both actors valid, nothing ends
        (0, (True, True), (False, False), (False, False)),
        # tick 1: actor 0's episode terminates at the goal; actor 1's is truncated (time limit)
        (1, (True, True), (True, True), (True, False)),
        # tick 2: a new episode; actor 1 has lost its grip (its tick is not a transition)
        (2, (True, False), (False, False), (False, False)),
        (3, (True, True), (False, False), (False, False)),
        (4, (True, True), (False, False), (False, False)),
    ]
    emitted = _push_ticks(3, ticks)

    from_tick_0, mask = emitted[2]
    assert np.all(mask)
    np.testing.assert_array_equal(from_tick_0.num_steps, [2, 2])  # cut after the episode end
    np.testing.assert_allclose(from_tick_0.reward, [1 + GAMMA * 2, 10 + GAMMA * 20], rtol=1e-6)
    np.testing.assert_array_equal(from_tick_0.next_obs[:, 0], [2, 2])
    # Termination stops the bootstrap; truncation keeps it.
    np.testing.assert_array_equal(from_tick_0.terminated, [True, False])

    from_tick_1, mask = emitted[3]
    np.testing.assert_array_equal(from_tick_1.num_steps, [1, 1])
    np.testing.assert_array_equal(from_tick_1.terminated, [True, False])

    from_tick_2, mask = emitted[4]
    # Actor 1's tick 2 is no transition: it is not stored.
    np.testing.assert_array_equal(mask, [True, False])
    np.testing.assert_array_equal(from_tick_2.num_steps[0], 3)


def test_a_lost_grip_cuts_the_chain_before_the_invalid_tick():
    ticks = [
        (0, (True, True), (False, False), (False, False)),
        (1, (True, False), (False, False), (False, False)),
        (2, (True, False), (False, False), (False, False)),
    ]
    (transition, mask) = _push_ticks(3, ticks)[2]
    np.testing.assert_array_equal(mask, [True, True])
    np.testing.assert_array_equal(transition.num_steps, [3, 1])
    np.testing.assert_allclose(transition.reward[1], 10.0)
    np.testing.assert_array_equal(transition.next_obs[:, 0], [3, 1])


def test_one_step_window_is_the_transition_itself():
    (transition, mask) = _push_ticks(1, [(5, (True, False), (False, True), (True, False))])[0]
    np.testing.assert_array_equal(mask, [True, False])
    np.testing.assert_array_equal(transition.reward, _tick(5).reward)
    np.testing.assert_array_equal(transition.num_steps, [1, 1])
    np.testing.assert_array_equal(transition.terminated, [True, False])


def test_bad_n_is_refused_with_the_value():
    with pytest.raises(ValueError, match="n_step=0"):
        window_init(_tick(0), 0)
