"""Functional ring-buffer replay shared by all robots (A-CTDE: one buffer, one policy)."""

import chex
import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class Transition:
    """One robot's transition; batched versions carry leading axes.

    The bootstrap discount of a transition is ``gamma**num_steps * (1 - terminated)``; a time-limit
    truncation is not a termination and must be stored with ``terminated=False``.
    """

    obs: jax.Array  # (D,) float32
    action: jax.Array  # (A,) float32 continuous, or () int32 discrete
    reward: jax.Array  # () float32, the (n-step) return accumulated over num_steps
    next_obs: jax.Array  # (D,) float32, the true next observation (before any auto-reset)
    terminated: jax.Array  # () bool, a true terminal state: no bootstrap
    num_steps: jax.Array  # () int32, n of the n-step return (1 for one-step)


@struct.dataclass
class ReplayState:
    """Ring buffer over any pytree of per-item arrays (usually a Transition)."""

    data: chex.ArrayTree  # pytree, every leaf (capacity, ...)
    insert_pos: jax.Array  # () int32, next slot to write
    size: jax.Array  # () int32, number of written slots, <= capacity
    capacity: int = struct.field(pytree_node=False)


def make_transition(
    obs_dim: int, action_dim: int | None = None, batch_shape: tuple[int, ...] = ()
) -> Transition:
    """Zero-filled Transition, e.g. as the example for ``replay_init``.

    Args:
        obs_dim: D.
        action_dim: A for continuous actions (f32 (A,)); None for discrete actions (int32 ()).
        batch_shape: leading axes.

    Returns:
        A Transition whose leaves have shapes ``batch_shape + per-item shape``.
    """
    action = (
        jnp.zeros(batch_shape, jnp.int32)
        if action_dim is None
        else jnp.zeros(batch_shape + (action_dim,), jnp.float32)
    )
    return Transition(
        obs=jnp.zeros(batch_shape + (obs_dim,), jnp.float32),
        action=action,
        reward=jnp.zeros(batch_shape, jnp.float32),
        next_obs=jnp.zeros(batch_shape + (obs_dim,), jnp.float32),
        terminated=jnp.zeros(batch_shape, bool),
        num_steps=jnp.ones(batch_shape, jnp.int32),
    )


def replay_init(example: chex.ArrayTree, capacity: int) -> ReplayState:
    """Allocates an empty buffer.

    Args:
        example: one unbatched item (e.g. a Transition with obs (D,)); only shapes/dtypes are used.
        capacity: number of slots (static).

    Returns:
        ReplayState with every leaf (capacity, ...) zero-filled, size 0.
    """
    if capacity < 1:
        raise ValueError(f"capacity must be >= 1, got {capacity}")
    data = jax.tree.map(
        lambda x: jnp.zeros((capacity,) + jnp.shape(x), jnp.asarray(x).dtype), example
    )
    return ReplayState(
        data=data,
        insert_pos=jnp.zeros((), jnp.int32),
        size=jnp.zeros((), jnp.int32),
        capacity=capacity,
    )


def replay_add(state: ReplayState, batch: chex.ArrayTree, mask: jax.Array) -> ReplayState:
    """Writes the rows of ``batch`` where ``mask`` is True, contiguously, wrapping around.

    Masked-in rows keep their order and occupy consecutive slots starting at ``insert_pos``;
    masked-out rows are scattered to an out-of-bounds index and dropped.

    Args:
        state: the buffer.
        batch: pytree like the buffer's items with a leading axis B (B <= capacity).
        mask: (B,) bool, which rows to store (e.g. robots that are alive).

    Returns:
        The updated buffer.
    """
    num_rows = mask.shape[0]
    chex.assert_rank(mask, 1)
    chex.assert_tree_shape_prefix(batch, (num_rows,))
    chex.assert_trees_all_equal_shapes_and_dtypes(
        jax.tree.map(lambda x: x[0], batch), jax.tree.map(lambda x: x[0], state.data)
    )
    # With B <= capacity, all written slots in one call are distinct, so the scatter is exact.
    assert num_rows <= state.capacity, f"batch of {num_rows} rows exceeds capacity {state.capacity}"
    mask = mask.astype(bool)
    slots = written_slots(state, mask)
    data = jax.tree.map(lambda buf, x: buf.at[slots].set(x, mode="drop"), state.data, batch)
    num_new = jnp.sum(mask, dtype=jnp.int32)
    return state.replace(
        data=data,
        insert_pos=(state.insert_pos + num_new) % state.capacity,
        size=jnp.minimum(state.size + num_new, state.capacity),
    )


def written_slots(state: ReplayState, mask: jax.Array) -> jax.Array:
    """(B,) int32 the slots `replay_add(state, batch, mask)` writes row b to: consecutive from
    ``insert_pos`` for the masked-in rows, wrapping around; ``capacity`` (out of bounds) for
    the others."""
    mask = mask.astype(bool)
    offsets = jnp.cumsum(mask.astype(jnp.int32)) - 1
    slots = (state.insert_pos + offsets) % state.capacity
    return jnp.where(mask, slots, state.capacity)


def replay_sample(key: jax.Array, state: ReplayState, batch_size: int) -> chex.ArrayTree:
    """Samples ``batch_size`` items uniformly with replacement from the written slots.

    Written slots are always ``[0, size)`` because writing starts at slot 0 and is contiguous.
    On an empty buffer it returns copies of the (zero) slot 0; callers sample after warm-up.

    Args:
        key: PRNG key.
        state: the buffer.
        batch_size: number of items (static).

    Returns:
        Pytree of items with leading axis batch_size.
    """
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(state.size, 1))
    out = replay_take(state, idx)
    chex.assert_tree_shape_prefix(out, (batch_size,))
    return out


def replay_take(state: ReplayState, slots: jax.Array) -> chex.ArrayTree:
    """The items in ``slots`` (B,) int, as a pytree with leading axis B (e.g. the slots that
    prioritised replay drew)."""
    return jax.tree.map(lambda x: x[slots], state.data)
