"""A sum tree over replay slots, for sampling in proportion to priority (Schaul et al. 2016).

The tree is one flat array: node 1 is the root, node i has children 2i and 2i+1, and the leaves
(one per slot, padded to a power of two) are nodes [leaves, 2 * leaves). Each node holds the sum
of the leaves under it, so a draw walks from the root to a leaf in log2(leaves) steps and a
priority change rewrites one path, whatever the capacity.
"""

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class SumTree:
    nodes: jax.Array  # (2 * leaves,) float32; node 0 unused
    leaves: int = struct.field(pytree_node=False)  # a power of two >= the capacity


def init(capacity: int) -> SumTree:
    """An all-zero tree over `capacity` slots (a slot of priority 0 is never drawn)."""
    leaves = 1 << max(capacity - 1, 0).bit_length()
    return SumTree(nodes=jnp.zeros(2 * leaves, jnp.float32), leaves=leaves)


def total(tree: SumTree) -> jax.Array:
    """() the sum of every slot's priority."""
    return tree.nodes[1]


def priorities(tree: SumTree, slots: jax.Array) -> jax.Array:
    """(...,) the priorities of `slots`."""
    return tree.nodes[tree.leaves + slots]


def update(tree: SumTree, slots: jax.Array, values: jax.Array, mask=None) -> SumTree:
    """Sets the priority of each of `slots` (B,) to `values` (B,), where `mask` (B,) holds.

    Where a slot appears twice, one of its values wins, as in a scatter. The levels above are
    then recomputed from their children, which is exact for repeated slots and shared parents
    and harmless anywhere else (a masked-out row recomputes slot 0's path).
    """
    mask = jnp.ones(slots.shape, bool) if mask is None else mask
    leaf = tree.leaves + jnp.where(mask, slots, 0)
    nodes = tree.nodes.at[jnp.where(mask, leaf, 2 * tree.leaves)].set(values, mode="drop")
    node = leaf
    for _ in range(tree.leaves.bit_length() - 1):
        node = node // 2
        nodes = nodes.at[node].set(nodes[2 * node] + nodes[2 * node + 1])
    return tree.replace(nodes=nodes)


def sample(key: jax.Array, tree: SumTree, batch_size: int) -> jax.Array:
    """(batch_size,) int32 slots, each drawn with probability priority / total.

    Stratified, as Schaul et al. sample: draw b falls in the b-th of batch_size equal shares of
    the total, so a batch covers the whole mass.
    """
    share = total(tree) / batch_size
    mass = (jnp.arange(batch_size) + jax.random.uniform(key, (batch_size,))) * share
    node = jnp.ones(batch_size, jnp.int32)
    for _ in range(tree.leaves.bit_length() - 1):
        left = tree.nodes[2 * node]
        # Rounding can leave `mass` a hair past this subtree's sum: never step into a subtree
        # of zero mass (slots never written).
        right = (mass >= left) & (tree.nodes[2 * node + 1] > 0)
        mass = jnp.where(right, mass - left, mass)
        node = 2 * node + right.astype(jnp.int32)
    return node - tree.leaves
