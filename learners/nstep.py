"""n-step returns for a replay buffer fed one tick at a time: a sliding window of ticks.

Every tick the training loop pushes each actor's one-step transition into a window of the last
n ticks and stores, instead, the n-step transition that starts at the window's oldest tick:

    reward    = r_0 + gamma r_1 + ... + gamma^(m-1) r_(m-1)
    next_obs  = next_obs_(m-1),  terminated = terminated_(m-1),  num_steps = m,

so that the learners' bootstrap discount ``gamma**num_steps * (1 - terminated)`` is right. The
chain is cut short (m < n) where the episode ended (terminated or truncated: the next tick
belongs to a new episode after the auto-reset) or where the actor's next tick is not a valid
transition (its robot lost its grip). A truncated chain still bootstraps from its last
``next_obs``; only ``terminated`` stops the bootstrap.
"""

import jax
import jax.numpy as jnp
from flax import struct

from .replay import Transition


@struct.dataclass
class NStepWindow:
    """The last n ticks of one-step transitions of every actor, oldest first."""

    transitions: Transition  # every leaf (n, num_actors, ...)
    stored: jax.Array  # (n, num_actors) bool, the tick is a valid transition of that actor
    done: jax.Array  # (n, num_actors) bool, the actor's episode ended at that tick


def window_init(example: Transition, n: int) -> NStepWindow:
    """An empty window for transitions shaped like ``example`` (leading axis num_actors)."""
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"n_step={n!r} is out of range; allowed integers >= 1")
    num_actors = example.terminated.shape[0]
    return NStepWindow(
        transitions=jax.tree.map(lambda x: jnp.zeros((n,) + x.shape, x.dtype), example),
        stored=jnp.zeros((n, num_actors), bool),
        done=jnp.zeros((n, num_actors), bool),
    )


def window_push(
    window: NStepWindow, transitions: Transition, stored: jax.Array, done: jax.Array
) -> NStepWindow:
    """Drops the oldest tick and appends this one (leading axis num_actors everywhere)."""

    def shift(old, new):
        return jnp.concatenate([old[1:], new[None].astype(old.dtype)], axis=0)

    return NStepWindow(
        transitions=jax.tree.map(shift, window.transitions, transitions),
        stored=shift(window.stored, stored),
        done=shift(window.done, done),
    )


def nstep_transition(window: NStepWindow, gamma: float) -> tuple[Transition, jax.Array]:
    """The n-step transition from the window's oldest tick, and whether to store it.

    Returns:
        A Transition with leading axis num_actors, and a (num_actors,) bool mask: the oldest
        tick was a valid transition (the padding of a window not yet full never is).
    """
    n = window.stored.shape[0]
    steps = window.transitions
    # Tick k is in the chain when every earlier tick of it continued the episode and the
    # actor's tick k is itself a valid transition.
    continues = ~window.done[:-1] & window.stored[1:]  # (n-1, A)
    in_chain = jnp.concatenate(
        [jnp.ones_like(window.stored[:1]), jnp.cumprod(continues, axis=0).astype(bool)], axis=0
    )  # (n, A)
    discounts = jnp.power(jnp.float32(gamma), jnp.arange(n, dtype=jnp.float32))[:, None]
    reward = jnp.sum(jnp.where(in_chain, discounts * steps.reward, 0.0), axis=0)
    num_steps = jnp.sum(in_chain, axis=0, dtype=jnp.int32)  # (A,) m >= 1
    last = num_steps - 1

    def at_last(x):  # (n, A, ...) -> (A, ...), the chain's last tick per actor
        index = last.reshape((1, -1) + (1,) * (x.ndim - 2))
        return jnp.take_along_axis(x, index, axis=0)[0]

    transition = Transition(
        obs=steps.obs[0],
        action=steps.action[0],
        reward=reward,
        next_obs=at_last(steps.next_obs),
        terminated=at_last(steps.terminated),
        num_steps=num_steps,
    )
    return transition, window.stored[0]
