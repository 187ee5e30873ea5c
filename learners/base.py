"""The container of pure functions every learner returns, and its state."""

from collections.abc import Callable
from typing import Any, NamedTuple

import chex
import jax
import jax.numpy as jnp
from flax import struct

from .replay import Transition

Metrics = dict[str, jax.Array]


@struct.dataclass
class LearnerState:
    """Everything a learner's functions evolve; a pytree, so it can be vmapped over seeds."""

    # online params. DQN: the Q net. DDPG/TD3: {"actor", "critic"}, every critic leaf with a
    # leading (num_critics,) axis (1 for DDPG, 2 for TD3).
    params: chex.ArrayTree
    target_params: chex.ArrayTree  # same structure as params
    opt_state: chex.ArrayTree  # optax state(s), same top-level keys as params
    step: jax.Array  # () int32, learning iterations (updates) done so far
    # (num_actors, A) float32 OU state (zeros if Gaussian); DQN: (num_actors, 0), or with
    # held exploration (num_actors, 2), each actor's held action and the ticks it has left
    noise: jax.Array


class Learner(NamedTuple):
    """Pure functions of a learner; all are jit- and vmap-able (``explore`` must be static).

    Attributes:
        init: ``init(key, obs_example (D,), num_actors) -> LearnerState``.
        act: ``act(key, state, obs (num_actors, D), explore) -> (action, state)``; actions are
            int32 (num_actors,) for discrete and float32 (num_actors, A) for continuous learners.
        reset_exploration: ``reset_exploration(state, mask (num_actors,) bool) -> state``,
            e.g. resets OU noise of actors whose episode ended.
        update: ``update(key, state, batch: Transition (B, ...)) -> (state, metrics)``,
            one learning iteration. DQN's also takes ``weights`` (B,), each transition's
            loss weight, and then also reports each one's ``td_abs`` (B,): prioritised
            replay.
        policy: ``policy(state, obs (num_actors, D)) -> action``, greedy and deterministic.
    """

    init: Callable[[jax.Array, jax.Array, int], LearnerState]
    act: Callable[[jax.Array, LearnerState, jax.Array, bool], tuple[jax.Array, LearnerState]]
    reset_exploration: Callable[[LearnerState, jax.Array], LearnerState]
    update: Callable[[jax.Array, LearnerState, Transition], tuple[LearnerState, Metrics]]
    policy: Callable[[LearnerState, jax.Array], jax.Array]


def bootstrap_discount(gamma: Any, batch: Transition) -> jax.Array:
    """``gamma**num_steps * (1 - terminated)`` per transition: (B,) float32."""
    n = batch.num_steps.astype(jnp.float32)
    return jnp.power(jnp.float32(gamma), n) * (1.0 - batch.terminated.astype(jnp.float32))


def check_range(name: str, value: Any, low: float, high: float, *, low_open=False, high_open=False):
    """Raises ValueError naming the field, its value and the allowed range."""
    ok_low = value > low if low_open else value >= low
    ok_high = value < high if high_open else value <= high
    if not (ok_low and ok_high):
        lb = "(" if low_open else "["
        hb = ")" if high_open else "]"
        raise ValueError(f"{name}={value!r} is outside the allowed range {lb}{low}, {high}{hb}")


def check_choice(name: str, value: Any, allowed: tuple) -> None:
    """Raises ValueError naming the field, its value and the allowed choices."""
    if value not in allowed:
        raise ValueError(f"{name}={value!r} is not allowed; choose one of {allowed}")


def check_hidden(name: str, value: Any) -> None:
    """Hidden widths must be a non-empty tuple of positive ints (tuple keeps configs hashable)."""
    if not (
        isinstance(value, tuple) and value and all(isinstance(w, int) and w > 0 for w in value)
    ):
        raise ValueError(f"{name}={value!r} must be a non-empty tuple of positive ints")


def global_norm(tree: chex.ArrayTree) -> jax.Array:
    """L2 norm of all leaves together (optax renames its helper across versions)."""
    return jnp.sqrt(sum(jnp.sum(jnp.square(x)) for x in jax.tree.leaves(tree)))
