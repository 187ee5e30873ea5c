"""Prioritised replay: new transitions at the largest priority, draws weighted back, DQN only."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm import prioritised_replay
from jaxswarm.config import fast_config
from jaxswarm.learners import sumtree
from jaxswarm.train import make_train
from tests.jaxswarm.test_train import tiny


def test_new_slots_get_the_largest_priority_and_learned_ones_their_td_error():
    priorities = prioritised_replay.init(6)
    priorities = prioritised_replay.added(
        priorities, jnp.array([0, 1, 2, 6]), jnp.array([True, True, True, False])
    )
    np.testing.assert_array_equal(
        sumtree.priorities(priorities.tree, jnp.arange(6)), [1, 1, 1, 0, 0, 0]
    )
    priorities = prioritised_replay.learned(
        priorities, jnp.array([0, 2]), jnp.array([3.0, 0.0]), 0.5
    )
    stored = np.asarray(sumtree.priorities(priorities.tree, jnp.arange(3)))
    floor = prioritised_replay.PRIORITY_FLOOR
    np.testing.assert_allclose(stored, [(3 + floor) ** 0.5, 1.0, floor**0.5], rtol=1e-6)
    assert float(priorities.largest) == pytest.approx((3 + floor) ** 0.5)
    added = prioritised_replay.added(priorities, jnp.array([3]), jnp.array([True]))
    assert float(sumtree.priorities(added.tree, jnp.array([3]))[0]) == float(priorities.largest)


def test_weights_undo_the_draws_bias_and_peak_at_one():
    priorities = prioritised_replay.init(4)
    priorities = prioritised_replay.learned(
        priorities, jnp.arange(4), jnp.array([1.0, 2.0, 3.0, 4.0]), 1.0
    )
    slots, weights = prioritised_replay.draw(jax.random.key(0), priorities, jnp.array(4), 64, 1.0)
    # beta 1: weight proportional to 1 / priority, the largest 1 (the least likely slot drawn)
    p = np.asarray(sumtree.priorities(priorities.tree, slots))
    np.testing.assert_allclose(np.asarray(weights), p.min() / p, rtol=1e-5)
    _, flat = prioritised_replay.draw(jax.random.key(0), priorities, jnp.array(4), 64, 0.0)
    np.testing.assert_array_equal(flat, np.ones(64))  # beta 0: no correction


def test_training_keeps_a_priority_for_every_stored_transition_and_learns_them():
    config = tiny("dqn", "ic", num_envs=2, replay_priority=0.6, learning_starts=10)
    trainer = make_train(config)
    carry = jax.jit(lambda k: trainer.run_chunk(trainer.init(k), 40))(jax.random.key(0))
    size, tree = int(carry.replay.size), carry.priorities.tree
    stored = np.asarray(sumtree.priorities(tree, jnp.arange(tree.leaves)))
    assert size == 320 and np.all(stored[:size] > 0) and np.all(stored[size:] == 0)
    # drawn transitions took their TD errors' priorities; the rest still hold the largest
    assert len(np.unique(stored[:size])) > 50
    assert float(sumtree.total(tree)) == pytest.approx(stored.sum(), rel=1e-5)


@pytest.mark.parametrize("field, value", [("replay_priority", 1.5), ("replay_correction", -0.1)])
def test_range_checks_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        fast_config(algo="dqn", **{field: value})


def test_only_for_dqn_and_ddqn():
    with pytest.raises(ValueError, match="replay_priority=0.5 needs algo in"):
        fast_config(algo="td3", replay_priority=0.5)
