"""The sum tree: draws in proportion to priority, exact sums after repeated and masked writes."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxswarm.learners import sumtree


def _tree(values, capacity):
    tree = sumtree.init(capacity)
    return sumtree.update(tree, jnp.arange(len(values)), jnp.asarray(values, jnp.float32))


def test_every_node_is_the_sum_of_its_leaves_after_repeated_and_masked_writes():
    tree = _tree([1.0, 2.0, 0.5, 4.0, 3.0], capacity=6)
    assert tree.leaves == 8
    # slot 1 written twice with the same value; slot 5's row is masked out
    tree = sumtree.update(
        tree,
        jnp.array([1, 3, 1, 5]),
        jnp.array([7.0, 0.0, 7.0, 9.0]),
        jnp.array([True, True, True, False]),
    )
    leaves = np.asarray(tree.nodes[tree.leaves :])
    np.testing.assert_array_equal(leaves, [1.0, 7.0, 0.5, 0.0, 3.0, 0.0, 0.0, 0.0])
    nodes = np.asarray(tree.nodes)
    for node in range(1, tree.leaves):
        assert nodes[node] == nodes[2 * node] + nodes[2 * node + 1]
    assert float(sumtree.total(tree)) == 11.5


def test_draws_follow_the_priorities_and_never_pick_an_empty_slot():
    values = np.array([1.0, 0.0, 3.0, 0.5, 2.5, 1.0, 0.0])  # capacity 7 in 8 leaves
    tree = _tree(values, capacity=7)
    draws = np.concatenate(
        [np.asarray(sumtree.sample(jax.random.key(k), tree, 512)) for k in range(20)]
    )
    counts = np.bincount(draws, minlength=8)
    assert counts[1] == counts[6] == counts[7] == 0
    expected = values / values.sum() * draws.size
    # stratified draws: far tighter than binomial noise (sd of about 60 on the largest)
    np.testing.assert_allclose(counts[:7], expected, atol=30)
    np.testing.assert_array_equal(sumtree.priorities(tree, jnp.array([2, 4])), [3.0, 2.5])
