"""TD errors and losses against values worked out by hand."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.learners import (
    double_q_learning_td_error,
    losses,
    q_learning_td_error,
    td_error,
    td_loss,
)

Q_TM1 = jnp.array([[1.0, 2.0, 3.0], [0.5, -1.0, 0.0]])
A_TM1 = jnp.array([2, 1])
R_T = jnp.array([1.0, -1.0])
DISCOUNT_T = jnp.array([0.5, 0.0])
Q_T = jnp.array([[4.0, 0.0, 2.0], [10.0, 10.0, 10.0]])


def test_q_learning_td_error_by_hand():
    # row 0: target = 1 + 0.5 * max(4, 0, 2) = 3; q_tm1[2] = 3 -> td 0
    # row 1: terminal (discount 0), q_tm1[1] set to -3: target = -1 -> td = -1 - (-3) = 2
    q_tm1 = Q_TM1.at[1, 1].set(-3.0)
    td = q_learning_td_error(q_tm1, A_TM1, R_T, DISCOUNT_T, Q_T)
    np.testing.assert_allclose(td, [0.0, 2.0])


def test_q_learning_unbatched_matches_batched():
    td = q_learning_td_error(Q_TM1[0], A_TM1[0], R_T[0], DISCOUNT_T[0], Q_T[0])
    assert td.shape == ()
    np.testing.assert_allclose(td, 0.0)


def test_double_q_learning_td_error_by_hand():
    # selector picks argmax([0, 5, 1]) = 1; value net gives q_t_value[1] = 0
    # target = 1 + 0.5 * 0 = 1; q_tm1[2] = 3 -> td = -2
    # (plain Q-learning would use max(q_t_value) = 4: target 3, td 0)
    q_t_selector = jnp.array([[0.0, 5.0, 1.0], [1.0, 0.0, 0.0]])
    td = double_q_learning_td_error(Q_TM1, A_TM1, R_T, DISCOUNT_T, Q_T, q_t_selector)
    # row 1: discount 0 -> target -1; q_tm1[1] = -1 -> td 0
    np.testing.assert_allclose(td, [-2.0, 0.0])


def test_munchausen_td_error_by_hand():
    # tau 1, alpha 0.5. The target net's q at s_tm1 and at s_t are both [ln 3, 0]: pi = [3/4, 1/4].
    # Soft value at s_t: tau * logsumexp(q / tau) = ln 4 (the softmax-weighted q - tau log pi).
    # Row 0 took action 1: tau log pi = ln(1/4) = -1.386, clipped to the floor -1 -> bonus -0.5;
    #   target = 1 - 0.5 + 0.5 ln 4 = 0.5 + ln 2.
    # Row 1 took action 0: bonus 0.5 ln(3/4); target = 1 + 0.5 ln(3/4) + 0.5 ln 4 = 1 + 0.5 ln 3.
    q = jnp.array([[np.log(3.0), 0.0], [np.log(3.0), 0.0]])
    td = losses.munchausen_q_learning_td_error(
        jnp.zeros((2, 2)), jnp.array([1, 0]), jnp.ones(2), jnp.full(2, 0.5), q, q,
        tau=1.0, alpha=0.5, log_pi_floor=-1.0,
    )  # fmt: skip
    np.testing.assert_allclose(td, [0.5 + np.log(2.0), 1.0 + 0.5 * np.log(3.0)], rtol=1e-6)


def test_munchausen_without_its_bonus_and_temperature_is_q_learning():
    # alpha 0 drops the bonus; as tau -> 0 the softmax policy is the greedy one, the soft value
    # the max
    q_tm1_target = jnp.array([[0.0, 5.0, 1.0], [1.0, 0.0, 0.0]])
    td = losses.munchausen_q_learning_td_error(
        Q_TM1, A_TM1, R_T, DISCOUNT_T, Q_T, q_tm1_target, tau=1e-4, alpha=0.0, log_pi_floor=-1.0
    )
    np.testing.assert_allclose(
        td, q_learning_td_error(Q_TM1, A_TM1, R_T, DISCOUNT_T, Q_T), atol=1e-3
    )


def test_td_error_by_hand():
    # 2 + 0.9 * 10 - 5 = 6 ; 1 + 0 * 3 - 1 = 0
    td = td_error(jnp.array([5.0, 1.0]), jnp.array([2.0, 1.0]), jnp.array([0.9, 0.0]), 10.0)
    np.testing.assert_allclose(td, [6.0, 0.0], rtol=1e-6)


def test_targets_carry_no_gradient():
    # d td / d q_t must be zero: only q_tm1 is trained.
    grad = jax.grad(lambda q_t: q_learning_td_error(Q_TM1, A_TM1, R_T, DISCOUNT_T, q_t).sum())(Q_T)
    np.testing.assert_array_equal(grad, 0.0)
    grad = jax.grad(lambda q: q_learning_td_error(q, A_TM1, R_T, DISCOUNT_T, Q_T).sum())(Q_TM1)
    # -1 at the taken actions only
    np.testing.assert_array_equal(grad, [[0.0, 0.0, -1.0], [0.0, -1.0, 0.0]])


@pytest.mark.parametrize(
    "kind, expected",
    [
        # td = [0.5, -2, 3]
        ("mse", (0.25 + 4.0 + 9.0) / 3),  # mean(td^2) = 13.25 / 3
        ("l1", (0.5 + 2.0 + 3.0) / 3),  # mean(|td|) = 5.5 / 3
        ("huber", (0.125 + 1.5 + 2.5) / 3),  # 0.5*0.25, 2-0.5, 3-0.5 -> 4.125 / 3
    ],
)
def test_td_loss_by_hand(kind, expected):
    np.testing.assert_allclose(td_loss(jnp.array([0.5, -2.0, 3.0]), kind), expected, rtol=1e-6)


def test_td_loss_rejects_unknown_kind():
    with pytest.raises(ValueError, match="loss kind"):
        td_loss(jnp.zeros(3), "l3")


def test_categorical_projection_by_hand():
    support = jnp.array([0.0, 1.0, 2.0])
    at_one = jnp.array([0.0, 1.0, 0.0])
    project = lambda r, d: np.asarray(losses.categorical_projection(support, at_one, r, d))
    # 0.5 + 1 lands half-way between the returns 1 and 2.
    np.testing.assert_allclose(project(jnp.float32(0.5), jnp.float32(1.0)), [0.0, 0.5, 0.5])
    # A terminal transition (discount 0) puts all the mass on its reward, 0.25 of the way to 1.
    np.testing.assert_allclose(project(jnp.float32(0.25), jnp.float32(0.0)), [0.75, 0.25, 0.0])
    # Returns past the support's ends are clipped onto them.
    np.testing.assert_allclose(project(jnp.float32(10.0), jnp.float32(1.0)), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(project(jnp.float32(-10.0), jnp.float32(1.0)), [1.0, 0.0, 0.0])


def test_categorical_projection_keeps_mass_and_mean_inside_the_support():
    support = jnp.linspace(-10.0, 10.0, 41)
    keys = jax.random.split(jax.random.key(0), 3)
    # Targets well inside the support: r + d z stays within [-10, 10] for |z| <= 5.
    probs = jax.nn.softmax(jax.random.normal(keys[0], (64, 41)) - 20.0 * (jnp.abs(support) > 5))
    r = jax.random.uniform(keys[1], (64,), minval=-2.0, maxval=2.0)
    d = jax.random.uniform(keys[2], (64,), minval=0.0, maxval=1.0)
    projected = losses.categorical_projection(support, probs, r, d)
    np.testing.assert_allclose(jnp.sum(projected, -1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(projected @ support, r + d * (probs @ support), atol=1e-4)


def test_categorical_td_loss_is_least_at_the_target():
    target = jnp.array([[0.2, 0.5, 0.3]])
    at_target = losses.categorical_td_loss(jnp.log(target), target)
    elsewhere = losses.categorical_td_loss(jnp.zeros((1, 3)), target)
    np.testing.assert_allclose(at_target, -jnp.sum(target * jnp.log(target)), rtol=1e-6)
    assert elsewhere > at_target


@pytest.mark.parametrize("double", [False, True])
def test_categorical_q_learning_by_hand(double):
    # Support [0, 1, 2]; two actions at t. The target net expects 2 from action 0 (all mass on 2)
    # and 1 from action 1, so it picks 0; Double DQN's selector picks 1 instead.
    support = jnp.array([0.0, 1.0, 2.0])
    logits_t = jnp.log(jnp.array([[[1e-9, 1e-9, 1.0], [1e-9, 1.0, 1e-9]]]))  # (1, 2, 3)
    logits_tm1 = jnp.array([[[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]])  # the action taken is 1
    selector = jnp.array([[0.0, 5.0]]) if double else None
    cross_entropy, td = losses.categorical_q_learning(
        logits_tm1, jnp.array([1]), jnp.array([0.5]), jnp.array([0.5]), logits_t, support, selector
    )
    # 0.5 + 0.5 * 2 = 1.5 splits between 1 and 2; Double: 0.5 + 0.5 * 1 = 1 lands on 1.
    target = np.array([0.0, 1.0, 0.0]) if double else np.array([0.0, 0.5, 0.5])
    log_p = np.asarray(jax.nn.log_softmax(logits_tm1[0, 1]))
    np.testing.assert_allclose(cross_entropy, [-np.sum(target * log_p)], rtol=1e-5)
    np.testing.assert_allclose(td, [target @ support - np.exp(log_p) @ support], rtol=1e-5)
