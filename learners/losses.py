"""TD errors and losses (rlax-style names; leading batch axes are broadcast).

Naming: ``q_tm1`` values at time t-1, ``a_tm1`` the action taken, ``r_t`` the reward received,
``discount_t`` the bootstrap discount (gamma**n * (1 - terminated)), ``q_t``/``v_t`` values at t.
Targets are wrapped in ``stop_gradient``: gradients flow only through the t-1 estimates.
"""

import jax
import jax.numpy as jnp

LOSS_KINDS = ("mse", "l1", "huber")


def _select(q: jax.Array, a: jax.Array) -> jax.Array:
    return jnp.take_along_axis(q, a[..., None].astype(jnp.int32), axis=-1)[..., 0]


def q_learning_td_error(
    q_tm1: jax.Array, a_tm1: jax.Array, r_t: jax.Array, discount_t: jax.Array, q_t: jax.Array
) -> jax.Array:
    """Q-learning TD error ``r_t + discount_t * max_a q_t[a] - q_tm1[a_tm1]``.

    Args:
        q_tm1: (..., num_actions) online Q values at t-1.
        a_tm1: (...,) int actions taken at t-1.
        r_t: (...,) rewards.
        discount_t: (...,) bootstrap discounts.
        q_t: (..., num_actions) target-network Q values at t.

    Returns:
        (...,) TD errors.
    """
    target = jax.lax.stop_gradient(r_t + discount_t * jnp.max(q_t, axis=-1))
    return target - _select(q_tm1, a_tm1)


def double_q_learning_td_error(
    q_tm1: jax.Array,
    a_tm1: jax.Array,
    r_t: jax.Array,
    discount_t: jax.Array,
    q_t_value: jax.Array,
    q_t_selector: jax.Array,
) -> jax.Array:
    """Double Q-learning TD error (van Hasselt et al., 2016).

    ``r_t + discount_t * q_t_value[argmax q_t_selector] - q_tm1[a_tm1]``: the online network
    selects the next action, the target network evaluates it.

    Args:
        q_tm1: (..., num_actions) online Q values at t-1.
        a_tm1: (...,) int actions taken at t-1.
        r_t: (...,) rewards.
        discount_t: (...,) bootstrap discounts.
        q_t_value: (..., num_actions) target-network Q values at t.
        q_t_selector: (..., num_actions) online-network Q values at t.

    Returns:
        (...,) TD errors.
    """
    a_t = jnp.argmax(q_t_selector, axis=-1)
    target = jax.lax.stop_gradient(r_t + discount_t * _select(q_t_value, a_t))
    return target - _select(q_tm1, a_tm1)


def munchausen_q_learning_td_error(
    q_tm1: jax.Array,
    a_tm1: jax.Array,
    r_t: jax.Array,
    discount_t: jax.Array,
    q_t: jax.Array,
    q_tm1_target: jax.Array,
    tau: float,
    alpha: float,
    log_pi_floor: float,
) -> jax.Array:
    """Munchausen Q-learning TD error (Vieillard et al., 2020).

    The target network's Q values define a softmax policy ``pi = softmax(q / tau)``. The target
    adds ``alpha * clip(tau * log pi(a_tm1 | s_tm1), log_pi_floor, 0)`` to the reward, a penalty
    on actions the current policy deems worse than its greedy one (zero for the greedy action as
    tau -> 0, so it widens the gap between the best action and the rest), and bootstraps with
    the soft value ``sum_a pi(a | s_t) (q_t[a] - tau log pi(a | s_t))`` instead of the max.

    Args:
        q_tm1: (..., num_actions) online Q values at t-1.
        a_tm1: (...,) int actions taken at t-1.
        r_t: (...,) rewards.
        discount_t: (...,) bootstrap discounts.
        q_t: (..., num_actions) target-network Q values at t.
        q_tm1_target: (..., num_actions) target-network Q values at t-1.
        tau: softmax temperature, in reward units.
        alpha: weight of the log-policy bonus; 0 gives soft Q-learning.
        log_pi_floor: lower clip of ``tau * log pi`` (< 0): keeps the bonus bounded.

    Returns:
        (...,) TD errors.
    """
    tau_log_pi_tm1 = tau * jax.nn.log_softmax(q_tm1_target / tau, axis=-1)
    bonus = alpha * jnp.clip(_select(tau_log_pi_tm1, a_tm1), log_pi_floor, 0.0)
    # sum_a pi (q - tau log pi) is tau * logsumexp(q / tau): one softmax, not two.
    soft_v_t = tau * jax.nn.logsumexp(q_t / tau, axis=-1)
    target = jax.lax.stop_gradient(r_t + bonus + discount_t * soft_v_t)
    return target - _select(q_tm1, a_tm1)


def td_error(v_tm1: jax.Array, r_t: jax.Array, discount_t: jax.Array, v_t: jax.Array) -> jax.Array:
    """TD(0) error ``r_t + discount_t * v_t - v_tm1`` (e.g. v = Q(s, a) of DDPG's critic).

    Args:
        v_tm1: (...,) estimates at t-1.
        r_t: (...,) rewards.
        discount_t: (...,) bootstrap discounts.
        v_t: (...,) target-network values at t.

    Returns:
        (...,) TD errors.
    """
    return jax.lax.stop_gradient(r_t + discount_t * v_t) - v_tm1


def td_loss(td: jax.Array, kind: str = "mse", weights: jax.Array | None = None) -> jax.Array:
    """Mean loss over all TD errors, each weighted by `weights` when given.

    Conventions follow PyTorch's losses, which the paper's implementation is assumed to use,
    so learning rates carry over: ``"mse"`` is ``mean(td**2)`` (no 1/2 factor, as
    ``nn.MSELoss``), ``"l1"`` is ``mean(|td|)``, ``"huber"`` is ``nn.SmoothL1Loss`` with
    delta 1: ``mean(0.5 td**2 if |td| < 1 else |td| - 0.5)``.

    Args:
        td: (...) TD errors.
        kind: one of ``LOSS_KINDS`` (static).
        weights: None, or weights broadcast against ``td`` (prioritised replay's importance
            corrections).

    Returns:
        () scalar loss.
    """
    if kind == "mse":
        each = jnp.square(td)
    elif kind == "l1":
        each = jnp.abs(td)
    elif kind == "huber":
        abs_td = jnp.abs(td)
        each = jnp.where(abs_td < 1.0, 0.5 * jnp.square(td), abs_td - 0.5)
    else:
        raise ValueError(f"loss kind must be one of {LOSS_KINDS}, got {kind!r}")
    return jnp.mean(each if weights is None else weights * each)


def categorical_projection(
    support: jax.Array, probs_t: jax.Array, r_t: jax.Array, discount_t: jax.Array
) -> jax.Array:
    """The distribution of ``r_t + discount_t * Z_t`` on ``support`` (Bellemare et al., 2017).

    Z_t puts mass ``probs_t`` on the evenly spaced returns of ``support``; each shifted return,
    clipped to the support's ends, splits its mass between the two returns of the support
    beside it, in proportion to how near it lies to each (a triangular kernel one spacing wide).

    Args:
        support: (K,) evenly spaced returns, increasing.
        probs_t: (..., K) target probabilities at t.
        r_t: (...,) rewards.
        discount_t: (...,) bootstrap discounts.

    Returns:
        (..., K) probabilities on ``support``, as a target (no gradient).
    """
    spacing = support[1] - support[0]
    shifted = jnp.clip(r_t[..., None] + discount_t[..., None] * support, support[0], support[-1])
    # weight[..., i, j]: the share of shifted return j that lands on support return i.
    weight = jnp.clip(1.0 - jnp.abs(shifted[..., None, :] - support[:, None]) / spacing, 0.0, 1.0)
    return jax.lax.stop_gradient(jnp.einsum("...ij,...j->...i", weight, probs_t))


def categorical_td_loss(logits_tm1: jax.Array, target_probs: jax.Array) -> jax.Array:
    """Mean cross-entropy of the online distributions (logits (..., K)) to their targets."""
    log_probs = jax.nn.log_softmax(logits_tm1, axis=-1)
    return jnp.mean(-jnp.sum(target_probs * log_probs, axis=-1))


def expected_return(logits: jax.Array, support: jax.Array) -> jax.Array:
    """(..., K) logits of distributions on ``support`` (K,) -> (...,) their mean returns."""
    return jax.nn.softmax(logits, axis=-1) @ support


def categorical_q_learning(
    logits_tm1: jax.Array,
    a_tm1: jax.Array,
    r_t: jax.Array,
    discount_t: jax.Array,
    logits_t: jax.Array,
    support: jax.Array,
    q_t_selector: jax.Array | None = None,
) -> tuple[jax.Array, jax.Array]:
    """Distributional (C51) Q-learning (Bellemare et al., 2017) for discrete actions.

    The next action is the argmax of the target network's expected returns, or of
    ``q_t_selector`` (Double DQN's online values); its return distribution, shifted by the
    reward and discount, is projected on ``support`` and is the target of the taken action's.

    Args:
        logits_tm1: (..., num_actions, K) online logits at t-1.
        a_tm1: (...,) int actions taken at t-1.
        r_t: (...,) rewards.
        discount_t: (...,) bootstrap discounts.
        logits_t: (..., num_actions, K) target-network logits at t.
        support: (K,) evenly spaced returns, increasing.
        q_t_selector: None, or (..., num_actions) values that choose the next action.

    Returns:
        (cross-entropy (...,) to minimise, the TD error of the expected returns (...,), with no
        gradient: for metrics and replay priorities).
    """
    probs_t = jax.nn.softmax(logits_t, axis=-1)
    selector = probs_t @ support if q_t_selector is None else q_t_selector
    a_t = jnp.argmax(selector, axis=-1)
    take = lambda x, a: jnp.take_along_axis(x, a[..., None, None], axis=-2)[..., 0, :]  # noqa: E731
    target = categorical_projection(support, take(probs_t, a_t), r_t, discount_t)
    log_probs_tm1 = jax.nn.log_softmax(take(logits_tm1, a_tm1.astype(jnp.int32)), axis=-1)
    cross_entropy = -jnp.sum(target * log_probs_tm1, axis=-1)
    td = (target - jnp.exp(log_probs_tm1)) @ support
    return cross_entropy, jax.lax.stop_gradient(td)
