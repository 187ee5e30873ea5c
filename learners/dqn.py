"""DQN and Double DQN (one module; the static ``double`` flag changes only the TD target)."""

import dataclasses

import jax
import jax.numpy as jnp
import optax

from .base import (
    Learner,
    LearnerState,
    Metrics,
    bootstrap_discount,
    check_choice,
    check_hidden,
    check_range,
    global_norm,
)
from .exploration import epsilon_greedy, held_epsilon_greedy, hold_reset, linear_epsilon
from .losses import (
    LOSS_KINDS,
    categorical_q_learning,
    double_q_learning_td_error,
    expected_return,
    munchausen_q_learning_td_error,
    q_learning_td_error,
    td_loss,
)
from .networks import DQN_HIDDEN, QNetwork
from .replay import Transition


@dataclasses.dataclass(frozen=True)
class DQNConfig:
    """DQN/DDQN hyperparameters; defaults are the paper's.

    Attributes:
        gamma: discount per environment step, in (0, 1].
        lr: Adam learning rate.
        buffer_size: replay capacity (used by the training loop, which owns the shared buffer).
        batch_size: transitions per learning iteration (used by the training loop).
        epsilon_start: epsilon at learning iteration 0.
        epsilon_end: epsilon floor.
        epsilon_decay: epsilon decrement per learning iteration.
        target_update_every: learning iterations between hard target copies.
        hidden: hidden layer widths of the Q network.
        double: Double DQN target (online net selects, target net evaluates).
        loss: TD loss kind, see ``losses.td_loss``.
        max_grad_norm: global-norm gradient clipping; None disables it.
        lr_anneal_steps: updates over which the learning rate falls linearly to a tenth;
            None keeps it constant (the paper).
        lr_anneal: whether the training loop sets ``lr_anneal_steps`` to the run's updates;
            None follows the run's own ``lr_anneal`` (a per-algorithm choice of a preset).
        layer_norm: LayerNorm in the Q network's hidden layers (not in the paper).
        dueling: a value head and an advantage head in place of the Q network's output layer
            (``networks.QNetwork``; not in the paper).
        hold_exponent: None explores epsilon-greedy, one random action a tick (the paper);
            a number > 1 holds each random action for n ticks, P(n) ~ n**-hold_exponent up to
            `max_hold` (``exploration.held_epsilon_greedy``; not in the paper).
        max_hold: the longest hold, ticks.
        munchausen_alpha: None bootstraps with the max (or Double DQN's choice); a weight in
            (0, 1] gives Munchausen DQN (``losses.munchausen_q_learning_td_error``; not in the
            paper), whose softmax policy replaces both, so it needs ``double`` False.
        munchausen_tau: Munchausen DQN's softmax temperature, in reward units.
        munchausen_floor: Munchausen DQN's lower clip of ``tau * log pi`` (< 0).
        ensemble: how many Q networks learn side by side (``networks.QNetwork``'s
            ``members``; not in the paper). Each is initialised apart and bootstraps from its
            own target network on the same batches; acting (greedy and exploring) takes the
            argmax of their mean Q, so a wedge that one network's error prefers must convince
            the others too. 1 is the paper's single network.
        atoms: 1 for a network that outputs Q (the paper); more for a distributional one (C51,
            Bellemare et al. 2017; ``networks.QNetwork``'s ``atoms``) over that many returns
            evenly spaced from ``v_min`` to ``v_max``, trained by cross-entropy to the projected
            target distribution; acting takes the argmax of the expected returns.
        v_min: the lowest return of a distributional network's support; targets past either
            end are clipped. The defaults suit the "push" reward, as TD3's ``critic_v_min``.
        v_max: the highest return of a distributional network's support.
    """

    gamma: float = 0.99997
    lr: float = 1e-4
    buffer_size: int = 1_000_000
    batch_size: int = 100
    epsilon_start: float = 1.0
    epsilon_end: float = 0.01
    epsilon_decay: float = 1e-6
    target_update_every: int = 1000
    hidden: tuple[int, ...] = DQN_HIDDEN
    double: bool = False
    loss: str = "mse"
    max_grad_norm: float | None = None
    lr_anneal_steps: int | None = None
    lr_anneal: bool | None = None
    layer_norm: bool = False
    dueling: bool = False
    hold_exponent: float | None = None
    max_hold: int = 100
    munchausen_alpha: float | None = None
    munchausen_tau: float = 0.03
    munchausen_floor: float = -1.0
    ensemble: int = 1
    atoms: int = 1
    v_min: float = -150.0
    v_max: float = 10.0

    def __post_init__(self):
        check_range("gamma", self.gamma, 0.0, 1.0, low_open=True)
        check_choice("layer_norm", self.layer_norm, (False, True))
        check_choice("dueling", self.dueling, (False, True))
        check_range("lr", self.lr, 0.0, float("inf"), low_open=True, high_open=True)
        check_range("buffer_size", self.buffer_size, 1, float("inf"), high_open=True)
        check_range("batch_size", self.batch_size, 1, float("inf"), high_open=True)
        check_range("epsilon_start", self.epsilon_start, 0.0, 1.0)
        check_range("epsilon_end", self.epsilon_end, 0.0, self.epsilon_start)
        check_range("epsilon_decay", self.epsilon_decay, 0.0, 1.0)
        check_range("target_update_every", self.target_update_every, 1, float("inf"))
        check_hidden("hidden", self.hidden)
        check_choice("double", self.double, (False, True))
        check_choice("lr_anneal", self.lr_anneal, (None, False, True))
        if self.lr_anneal_steps is not None and (
            not isinstance(self.lr_anneal_steps, int) or self.lr_anneal_steps < 1
        ):
            raise ValueError(
                f"lr_anneal_steps={self.lr_anneal_steps!r} is out of range; allowed None or >= 1"
            )
        check_choice("loss", self.loss, LOSS_KINDS)
        if self.hold_exponent is not None:
            check_range("hold_exponent", self.hold_exponent, 1.0, float("inf"), low_open=True)
        check_range("max_hold", self.max_hold, 1, float("inf"), high_open=True)
        if self.munchausen_alpha is not None:
            check_range("munchausen_alpha", self.munchausen_alpha, 0.0, 1.0, low_open=True)
            if self.double:
                raise ValueError(
                    f"munchausen_alpha={self.munchausen_alpha!r} needs double=False: Munchausen"
                    " DQN bootstraps with its own softmax policy, not Double DQN's choice"
                )
        check_range("munchausen_tau", self.munchausen_tau, 0.0, float("inf"), low_open=True)
        check_range("munchausen_floor", self.munchausen_floor, -float("inf"), 0.0, high_open=True)
        check_range("ensemble", self.ensemble, 1, float("inf"), high_open=True)
        if not isinstance(self.atoms, int) or isinstance(self.atoms, bool) or self.atoms < 1:
            raise ValueError(
                f"atoms={self.atoms!r} is out of range; allowed an integer >= 1 (1: the Q "
                "network of the paper, more: a distribution over that many returns)"
            )
        if self.atoms > 1 and (self.atoms < 3 or not self.v_min < self.v_max):
            raise ValueError(
                f"atoms={self.atoms!r}, v_min={self.v_min!r}, v_max={self.v_max!r}: a "
                "distributional network needs at least 3 atoms and v_min < v_max"
            )
        if self.atoms > 1 and self.munchausen_alpha is not None:
            raise ValueError(
                f"munchausen_alpha={self.munchausen_alpha!r} needs atoms=1: Munchausen DQN "
                "bootstraps with a softmax over Q values, not over return distributions"
            )
        if self.atoms > 1 and self.loss != "mse":
            raise ValueError(
                f"loss={self.loss!r} does not apply with atoms={self.atoms}: a distributional "
                "network learns by cross-entropy; leave loss at 'mse'"
            )
        if self.max_grad_norm is not None:
            check_range("max_grad_norm", self.max_grad_norm, 0.0, float("inf"), low_open=True)


def make_optimizer(
    lr: float, max_grad_norm: float | None, anneal_steps: int | None = None
) -> optax.GradientTransformation:
    """Adam, optionally preceded by global-norm clipping.

    With `anneal_steps`, the learning rate falls linearly to a tenth of `lr` over that many
    updates and stays there: late updates then refine the policy instead of swinging it.
    """
    if anneal_steps:
        lr = optax.linear_schedule(lr, 0.1 * lr, anneal_steps)
    adam = optax.adam(lr)
    if max_grad_norm is None:
        return adam
    return optax.chain(optax.clip_by_global_norm(max_grad_norm), adam)


def q_network(config: DQNConfig, num_actions: int = 9) -> QNetwork:
    """The Q network `make_dqn` learns with `config` (its widths, LayerNorm, dueling head,
    ensemble and atoms): obs (..., D) -> (..., num_actions), or (ensemble, ..., num_actions),
    each with a trailing (atoms,) axis of logits for a distributional network."""
    return QNetwork(
        num_actions=num_actions,
        hidden=config.hidden,
        layer_norm=config.layer_norm,
        dueling=config.dueling,
        members=config.ensemble,
        atoms=config.atoms,
    )


def return_support(config: DQNConfig) -> jax.Array:
    """(atoms,) the returns a distributional network puts its probabilities on."""
    return jnp.linspace(config.v_min, config.v_max, config.atoms)


def q_values(config: DQNConfig, num_actions: int = 9):
    """(params, obs (..., D)) -> Q values (..., num_actions), or (ensemble, ..., num_actions):
    the outputs of `q_network`, or a distributional network's expected returns."""
    network = q_network(config, num_actions)
    if config.atoms == 1:
        return network.apply
    support = return_support(config)
    return lambda params, obs: expected_return(network.apply(params, obs), support)


def make_dqn(config: DQNConfig, obs_dim: int, num_actions: int = 9) -> Learner:
    """Builds the DQN (or DDQN if ``config.double``) learner.

    Args:
        config: hyperparameters.
        obs_dim: D, observation size.
        num_actions: number of discrete actions.

    Returns:
        A Learner; actions are int32 (num_actors,).
    """
    network = q_network(config, num_actions)
    expected_q = q_values(config, num_actions)
    support = return_support(config)
    members = config.ensemble

    def acting_q(params, obs: jax.Array) -> jax.Array:
        """(..., num_actions) the values actions are chosen by: the ensemble's mean."""
        q = expected_q(params, obs)
        return q if members == 1 else jnp.mean(q, axis=0)

    optimizer = make_optimizer(config.lr, config.max_grad_norm, config.lr_anneal_steps)
    hold_exponent = config.hold_exponent  # None: plain epsilon-greedy

    def init(key: jax.Array, obs_example: jax.Array, num_actors: int) -> LearnerState:
        assert obs_example.shape == (obs_dim,), f"obs_example {obs_example.shape} != ({obs_dim},)"
        params = network.init(key, obs_example.astype(jnp.float32))
        return LearnerState(
            params=params,
            target_params=params,
            opt_state=optimizer.init(params),
            step=jnp.zeros((), jnp.int32),
            # the holds of held_epsilon_greedy; none without them
            noise=jnp.zeros((num_actors, 0 if hold_exponent is None else 2), jnp.float32),
        )

    def epsilon(state: LearnerState) -> jax.Array:
        return linear_epsilon(
            state.step, config.epsilon_start, config.epsilon_end, config.epsilon_decay
        )

    def policy(state: LearnerState, obs: jax.Array) -> jax.Array:
        q_values = acting_q(state.params, obs)
        return jnp.argmax(q_values, axis=-1).astype(jnp.int32)

    def act(
        key: jax.Array, state: LearnerState, obs: jax.Array, explore: bool
    ) -> tuple[jax.Array, LearnerState]:
        if not explore:
            return policy(state, obs), state
        q_values = acting_q(state.params, obs)
        if hold_exponent is None:
            return epsilon_greedy(key, q_values, epsilon(state)), state
        action, hold = held_epsilon_greedy(
            key, q_values, epsilon(state), state.noise, hold_exponent, config.max_hold
        )
        return action, state.replace(noise=hold)

    def reset_exploration(state: LearnerState, mask: jax.Array) -> LearnerState:
        if hold_exponent is None:  # epsilon-greedy has no per-episode state
            return state
        return state.replace(noise=hold_reset(state.noise, mask))

    def loss_fn(params, target_params, batch: Transition, weights):
        q_tm1 = network.apply(params, batch.obs)
        q_t = network.apply(target_params, batch.next_obs)
        # (B,), or (members, B) for an ensemble: each member's TD error on the same transitions.
        transitions_shape = q_tm1.shape[:-1] if config.atoms == 1 else q_tm1.shape[:-2]
        per_member = lambda x: jnp.broadcast_to(x, transitions_shape)  # noqa: E731
        a_tm1, r_t = per_member(batch.action), per_member(batch.reward)
        discount_t = per_member(bootstrap_discount(config.gamma, batch))
        if config.atoms > 1:
            selector = expected_q(params, batch.next_obs) if config.double else None
            cross_entropy, td = categorical_q_learning(
                q_tm1, a_tm1, r_t, discount_t, q_t, support, selector
            )
            q_tm1 = expected_return(q_tm1, support)  # for the q_mean metric
        elif config.munchausen_alpha is not None:
            # With n-step returns the bonus is the first action's only: the replay keeps no
            # policy for the actions inside the n steps.
            td = munchausen_q_learning_td_error(
                q_tm1,
                a_tm1,
                r_t,
                discount_t,
                q_t,
                network.apply(target_params, batch.obs),
                config.munchausen_tau,
                config.munchausen_alpha,
                config.munchausen_floor,
            )
        elif config.double:
            q_t_selector = network.apply(params, batch.next_obs)
            td = double_q_learning_td_error(q_tm1, a_tm1, r_t, discount_t, q_t, q_t_selector)
        else:
            td = q_learning_td_error(q_tm1, a_tm1, r_t, discount_t, q_t)
        if config.atoms > 1:
            loss = jnp.mean(cross_entropy if weights is None else weights * cross_entropy)
        else:
            loss = td_loss(td, config.loss, weights)
        # (B,) each transition's |TD error| (the members' mean), for prioritised replay.
        td_abs = jnp.abs(td) if members == 1 else jnp.mean(jnp.abs(td), axis=0)
        aux = {"q_mean": jnp.mean(q_tm1), "td_abs_mean": jnp.mean(td_abs)}
        return loss, aux if weights is None else {**aux, "td_abs": td_abs}

    def update(
        key: jax.Array, state: LearnerState, batch: Transition, weights: jax.Array | None = None
    ) -> tuple[LearnerState, Metrics]:
        """One learning iteration on `batch` (B, ...). With `weights` (B,) (prioritised
        replay) each transition's loss is weighted, and the metrics, scalars otherwise, also
        hold each transition's |TD error| as "td_abs" (B,)."""
        del key  # DQN's update is deterministic given the batch
        (loss, aux), grads = jax.value_and_grad(loss_fn, has_aux=True)(
            state.params, state.target_params, batch, weights
        )
        updates, opt_state = optimizer.update(grads, state.opt_state, state.params)
        params = optax.apply_updates(state.params, updates)
        step = state.step + 1
        target_params = optax.periodic_update(
            params, state.target_params, step, config.target_update_every
        )
        new_state = state.replace(
            params=params, target_params=target_params, opt_state=opt_state, step=step
        )
        metrics = {
            "loss": loss,
            "grad_norm": global_norm(grads),
            "epsilon": epsilon(new_state),
            **aux,
        }
        return new_state, metrics

    return Learner(
        init=init, act=act, reset_exploration=reset_exploration, update=update, policy=policy
    )
