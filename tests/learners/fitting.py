"""Shared by the learner tests: many learning iterations on one fixed batch, in one program."""

import jax
import jax.numpy as jnp

from jaxswarm.learners import Learner, Transition


def fit(learner: Learner, batch: Transition, num_updates: int, seed: int = 0):
    """(state, metrics stacked over updates) after ``num_updates`` updates on ``batch``."""
    obs_dim = batch.obs.shape[-1]

    @jax.jit
    def run(key):
        key_init, key_updates = jax.random.split(key)
        state = learner.init(key_init, jnp.zeros(obs_dim), 1)
        return jax.lax.scan(
            lambda s, k: learner.update(k, s, batch),
            state,
            jax.random.split(key_updates, num_updates),
        )

    return run(jax.random.key(seed))
