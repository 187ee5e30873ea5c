"""Exploration schedules and noise processes (pure functions)."""

import jax
import jax.numpy as jnp


def linear_epsilon(step: jax.Array, start: float, end: float, decay_per_step: float) -> jax.Array:
    """Linearly decayed epsilon: ``max(end, start - decay_per_step * step)``.

    Args:
        step: () int, number of learning iterations so far.
        start: epsilon at step 0.
        end: floor.
        decay_per_step: decrement per step.

    Returns:
        () float32 epsilon.
    """
    step = jnp.asarray(step, jnp.float32)
    return jnp.maximum(end, start - decay_per_step * step).astype(jnp.float32)


def epsilon_greedy(key: jax.Array, q_values: jax.Array, epsilon: jax.Array) -> jax.Array:
    """Epsilon-greedy actions, one independent draw per row.

    Args:
        key: PRNG key.
        q_values: (B, num_actions).
        epsilon: () probability of a uniformly random action.

    Returns:
        (B,) int32 actions.
    """
    key_explore, key_action = jax.random.split(key)
    num_rows, num_actions = q_values.shape
    greedy = jnp.argmax(q_values, axis=-1).astype(jnp.int32)
    random = jax.random.randint(key_action, (num_rows,), 0, num_actions, jnp.int32)
    explore = jax.random.uniform(key_explore, (num_rows,)) < epsilon
    return jnp.where(explore, random, greedy)


def held_epsilon_greedy(
    key: jax.Array,
    q_values: jax.Array,
    epsilon: jax.Array,
    hold: jax.Array,
    exponent: float,
    max_hold: int,
) -> tuple[jax.Array, jax.Array]:
    """Epsilon-greedy whose random actions last: "ez-greedy" (Dabney et al. 2021).

    A row that is not holding explores with probability `epsilon`: it draws a random action and
    a duration n in 1..max_hold with P(n) proportional to n**-exponent, and repeats that action
    for n ticks. Here an action changes the wheel speeds by at most 1 cm/s a tick, so a random
    action that lasts one tick barely moves a robot off its greedy path; one held for tens of
    ticks turns or backs it out.

    Args:
        key: PRNG key.
        q_values: (B, num_actions).
        epsilon: () probability that a row which is not holding starts a random action.
        hold: (B, 2) float32, each row's (held action, ticks it still holds after this one).
        exponent: the duration's zeta exponent (> 1; larger: shorter holds).
        max_hold: the longest duration, ticks.

    Returns:
        (B,) int32 actions and the (B, 2) hold of the next tick.
    """
    key_explore, key_action, key_duration = jax.random.split(key, 3)
    num_rows, num_actions = q_values.shape
    greedy = jnp.argmax(q_values, axis=-1).astype(jnp.int32)
    random = jax.random.randint(key_action, (num_rows,), 0, num_actions, jnp.int32)
    durations = jnp.arange(1, max_hold + 1, dtype=jnp.float32)
    duration = 1 + jax.random.categorical(
        key_duration, -exponent * jnp.log(durations), shape=(num_rows,)
    )
    holding = hold[:, 1] > 0
    start = ~holding & (jax.random.uniform(key_explore, (num_rows,)) < epsilon)
    action = jnp.where(holding, hold[:, 0].astype(jnp.int32), jnp.where(start, random, greedy))
    left = jnp.where(holding, hold[:, 1] - 1, jnp.where(start, duration - 1, 0))
    return action, jnp.stack([action.astype(jnp.float32), left.astype(jnp.float32)], axis=-1)


def hold_reset(hold: jax.Array, mask: jax.Array) -> jax.Array:
    """Ends the holds of rows where ``mask`` (B,) is True (their episode ended)."""
    return hold.at[:, 1].set(jnp.where(mask, 0.0, hold[:, 1]))


def ou_init(num_actors: int, action_dim: int) -> jax.Array:
    """Zero Ornstein-Uhlenbeck state: (num_actors, action_dim) float32."""
    return jnp.zeros((num_actors, action_dim), jnp.float32)


def ou_step(
    key: jax.Array, noise: jax.Array, theta: float, sigma: float, dt: float = 1.0
) -> jax.Array:
    """One Euler-Maruyama step of ``dx = theta * (0 - x) dt + sigma dW``.

    Args:
        key: PRNG key.
        noise: (num_actors, A) current state x.
        theta: mean-reversion rate.
        sigma: diffusion scale.
        dt: time step.

    Returns:
        (num_actors, A) next state.
    """
    gauss = jax.random.normal(key, noise.shape, noise.dtype)
    return noise + theta * (0.0 - noise) * dt + sigma * jnp.sqrt(dt) * gauss


def ou_reset(noise: jax.Array, mask: jax.Array) -> jax.Array:
    """Zeroes the OU state of actors where ``mask`` (num_actors,) is True."""
    return jnp.where(mask[:, None], 0.0, noise).astype(noise.dtype)


def gaussian_noise(key: jax.Array, shape: tuple[int, ...], std: float) -> jax.Array:
    """Zero-mean Gaussian noise of the given shape and standard deviation (float32)."""
    return std * jax.random.normal(key, shape, jnp.float32)
