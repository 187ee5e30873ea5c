"""Prioritised replay (Schaul et al. 2016, proportional form) over the training loop's buffer.

A transition is drawn with probability p_i / sum p, p_i = (|TD error| + PRIORITY_FLOOR)**alpha
from its last update; a new one gets the largest priority yet, so that it is seen at least once
soon. Each drawn transition's loss is weighted by (size * P(i))**-beta / the batch's largest
such weight, which undoes the bias of the drawing as beta reaches 1 at the end of the run.
The priorities live in a sum tree (`learners.sumtree`) beside the buffer, one leaf a slot.
"""

import jax
import jax.numpy as jnp
from flax import struct

from jaxswarm.learners import sumtree

# Keeps a transition of zero TD error drawable.
PRIORITY_FLOOR = 1e-3


@struct.dataclass
class Priorities:
    tree: sumtree.SumTree  # one leaf per replay slot
    largest: jax.Array  # () float32, the largest priority stored so far


def init(capacity: int) -> Priorities:
    return Priorities(tree=sumtree.init(capacity), largest=jnp.ones((), jnp.float32))


def added(priorities: Priorities, slots: jax.Array, mask: jax.Array) -> Priorities:
    """Gives the slots just written (B,), where `mask` (B,) holds, the largest priority."""
    values = jnp.full(slots.shape, priorities.largest)
    return priorities.replace(tree=sumtree.update(priorities.tree, slots, values, mask))


def draw(key, priorities: Priorities, size, batch_size: int, beta):
    """-> (slots (batch_size,) int32, weights (batch_size,) float32), `size` slots written."""
    slots = sumtree.sample(key, priorities.tree, batch_size)
    probability = sumtree.priorities(priorities.tree, slots) / sumtree.total(priorities.tree)
    weights = jnp.power(size.astype(jnp.float32) * probability, -beta)
    return slots, weights / jnp.max(weights)


def learned(priorities: Priorities, slots, td_abs, alpha) -> Priorities:
    """The drawn slots' new priorities from their TD errors (batch_size,)."""
    values = jnp.power(td_abs + PRIORITY_FLOOR, alpha)
    tree = sumtree.update(priorities.tree, slots, values)
    return Priorities(tree=tree, largest=jnp.maximum(priorities.largest, jnp.max(values)))
