"""Epsilon schedule, epsilon-greedy (plain and held), Ornstein-Uhlenbeck and Gaussian noise."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxswarm.learners import (
    epsilon_greedy,
    gaussian_noise,
    held_epsilon_greedy,
    hold_reset,
    linear_epsilon,
    ou_init,
    ou_reset,
    ou_step,
)


def test_linear_epsilon_by_hand():
    eps = jax.vmap(lambda s: linear_epsilon(s, 1.0, 0.01, 1e-6))(
        jnp.array([0, 500_000, 989_999, 2_000_000])
    )
    # 1 - 0.5 = 0.5 ; 1 - 0.989999 = 0.010001 ; floor 0.01
    np.testing.assert_allclose(eps, [1.0, 0.5, 0.010001, 0.01], rtol=1e-4)
    assert eps.dtype == jnp.float32


def test_epsilon_greedy_extremes():
    q = jnp.tile(jnp.array([0.0, 3.0, 1.0]), (1000, 1))
    greedy = epsilon_greedy(jax.random.key(0), q, 0.0)
    assert greedy.dtype == jnp.int32 and greedy.shape == (1000,)
    np.testing.assert_array_equal(greedy, 1)
    random = np.asarray(epsilon_greedy(jax.random.key(1), q, 1.0))
    counts = np.bincount(random, minlength=3)
    assert counts.min() > 250  # ~333 each


def test_held_epsilon_greedy_repeats_its_random_actions():
    rows, max_hold = 4000, 50
    q = jnp.tile(jnp.array([0.0, 3.0, 1.0]), (rows, 1))
    step = jax.jit(lambda k, h, eps: held_epsilon_greedy(k, q, eps, h, 2.0, max_hold))
    idle = jnp.zeros((rows, 2))
    # epsilon 0: greedy, nobody holds
    action, hold = step(jax.random.key(0), idle, 0.0)
    np.testing.assert_array_equal(action, 1)
    np.testing.assert_array_equal(hold[:, 1], 0)
    # epsilon 1: every row starts a hold; durations 1..max_hold with P(n) ~ n**-2
    action, hold = step(jax.random.key(1), idle, 1.0)
    left = np.asarray(hold[:, 1])
    np.testing.assert_array_equal(hold[:, 0], action)
    assert left.min() == 0 and left.max() <= max_hold - 1
    weights = np.arange(1, max_hold + 1, dtype=float) ** -2.0
    for n in (1, 2, 3):
        expected = weights[n - 1] / weights.sum()
        assert abs(np.mean(left == n - 1) - expected) < 0.03, n
    # a holding row repeats its action whatever epsilon and the Q values say, counting down
    again, after = step(jax.random.key(2), hold, 0.0)
    holding = left > 0
    np.testing.assert_array_equal(np.asarray(again)[holding], np.asarray(action)[holding])
    np.testing.assert_array_equal(np.asarray(again)[~holding], 1)
    np.testing.assert_array_equal(after[:, 1], np.maximum(left - 1, 0))
    # an ended episode ends its row's hold, and only its row's
    mask = jnp.arange(rows) % 2 == 0
    reset = np.asarray(hold_reset(hold, mask))
    np.testing.assert_array_equal(reset[::2, 1], 0)
    np.testing.assert_array_equal(reset[1::2], np.asarray(hold)[1::2])


def test_ou_step_by_hand_and_statistics():
    noise = ou_init(3, 2)
    assert noise.shape == (3, 2) and noise.dtype == jnp.float32
    # sigma 0: pure mean reversion, x <- x - theta x dt = 1 - 0.15 * 0.5 = 0.925
    x = ou_step(jax.random.key(0), jnp.ones((3, 2)), 0.15, 0.0, dt=0.5)
    np.testing.assert_allclose(x, 0.925)
    # stationary std of the discrete process x' = (1 - theta) x + sigma n:
    # sigma / sqrt(1 - (1 - theta)^2) = 0.2 / sqrt(0.2775) ~= 0.3797
    keys = jax.random.split(jax.random.key(1), 3000)

    def body(x, key):
        x = ou_step(key, x, 0.15, 0.2)
        return x, x

    _, xs = jax.lax.scan(body, jnp.zeros((64, 2)), keys)
    np.testing.assert_allclose(np.std(np.asarray(xs[500:])), 0.3797, rtol=0.05)


def test_ou_reset_zeroes_selected_actors_only():
    noise = jnp.arange(6.0).reshape(3, 2) + 1
    out = ou_reset(noise, jnp.array([False, True, False]))
    np.testing.assert_array_equal(out, [[1, 2], [0, 0], [5, 6]])


def test_gaussian_noise_std():
    n = gaussian_noise(jax.random.key(0), (20_000,), 0.3)
    assert n.dtype == jnp.float32
    np.testing.assert_allclose(np.std(np.asarray(n)), 0.3, rtol=0.03)
