"""Global State Prediction (GSP) network: predicts the aggregate's heading change.

Each robot broadcasts a scalar; a GSP network maps the N broadcasts P (a failed robot's entry is
0) to one prediction in [-1, 1] of the (pre-scaled) heading change of the transported object.

Modes:
    ``"ddpg_paper"`` (the default, the paper's): its Algorithm 2. GSP is a full DDPG learner, the
        same ``make_ddpg`` code as the policy's, over transitions (P_t, pred_t, r_t, P_t+1,
        terminated): discount ``discount`` (0.99 unless set), target networks moved by ``tau``,
        Ornstein-Uhlenbeck noise added to the prediction when acting (the robots see the noisy
        prediction during training), critic weight decay.
    ``"ddpg"`` (the fast preset's): the prediction is the action of a one-step bandit. The
        actor Omega(P) outputs the prediction (tanh), the critic Q(P, pred) regresses the reward
        ``r = -1 + cos(reward_angle_scale * (label - pred))`` of an explored prediction, and the
        actor maximises Q(P, Omega(P)). No discount, no target networks.
    ``"mse"``: Omega(P) is regressed directly on the label with a mean squared error.

Why the fast preset uses the bandit: the label of tick t is the heading change over tick t, which
does not depend on later predictions, so the return that a discounted critic learns adds to the
one-step reward only the accuracy of future predictions, which the prediction made now does not
cause. Bootstrapping makes the critic's target noisier without making it more informative.
In the bandit the explored prediction ``clip(Omega(P) + N(0, noise_std), -1, 1)`` and its reward
are drawn at update time, from the current actor: for a reward that is a known function of
(label, prediction) this gives the critic the same kind of samples as storing the prediction
made when acting. benchmarks/README.md measures the two forms against each other
(`python -m benchmarks.gsp_forms`): the same success; neither predicts held-out labels better
than predicting 0 at the default label scale.
"""

import dataclasses
import functools
import math
from collections.abc import Callable
from typing import NamedTuple

import chex
import jax
import jax.numpy as jnp
import optax
from flax import struct

from .base import LearnerState, Metrics, check_choice, check_hidden, check_range
from .ddpg import DDPGConfig, make_ddpg
from .networks import DDPG_HIDDEN, Actor, Critic
from .replay import ReplayState, Transition, replay_add, replay_init, replay_sample

_INF = float("inf")
MODES = ("ddpg", "ddpg_paper", "mse")
PAPER_DISCOUNT = 0.99  # Lillicrap's gamma: the paper trains GSP "using DDPG", same settings


@dataclasses.dataclass(frozen=True)
class GSPConfig:
    """GSP hyperparameters.

    Attributes:
        mode: ``"ddpg_paper"`` (Algorithm 2, the default), ``"ddpg"`` (one-step bandit) or
            ``"mse"``.
        hidden: hidden widths of the actor and (ddpg modes) the critic.
        actor_lr: Adam learning rate of the actor in the ddpg modes.
        critic_lr: Adam learning rate of the critic in the ddpg modes.
        lr: Adam learning rate in mse mode.
        buffer_size: capacity of the GSP replay buffer.
        batch_size: samples per update.
        noise_std: std of the update-time exploration noise on predictions (``"ddpg"``).
        discount: the critic's discount. None: 0 in ``"ddpg"`` and ``"mse"`` (the only value
            they allow: the label at time t does not depend on later predictions), 0.99 in
            ``"ddpg_paper"``.
        tau: Polyak rate of the target networks (``"ddpg_paper"``).
        critic_weight_decay: L2 coefficient on the critic's kernels (``"ddpg_paper"``).
        ou_theta: OU mean reversion of the acting-time noise (``"ddpg_paper"``).
        ou_sigma: OU diffusion of the acting-time noise (``"ddpg_paper"``).
        reward_angle_scale: c in ``r = -1 + cos(c * (label - pred))``. With labels and
            predictions in [-1, 1] the error is at most 2, so c in (0, pi/2] keeps r monotone in
            |label - pred|; c = 1 (default) is the formula as written, c = pi/2 maps the largest
            error 2 to r = -2.
    """

    mode: str = "ddpg_paper"
    hidden: tuple[int, ...] = DDPG_HIDDEN
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    lr: float = 1e-3
    buffer_size: int = 100_000
    batch_size: int = 100
    noise_std: float = 0.1
    discount: float | None = None
    tau: float = 1e-3
    critic_weight_decay: float = 1e-2
    ou_theta: float = 0.15
    ou_sigma: float = 0.2
    reward_angle_scale: float = 1.0

    def __post_init__(self):
        check_choice("mode", self.mode, MODES)
        check_hidden("hidden", self.hidden)
        check_range("actor_lr", self.actor_lr, 0.0, _INF, low_open=True, high_open=True)
        check_range("critic_lr", self.critic_lr, 0.0, _INF, low_open=True, high_open=True)
        check_range("lr", self.lr, 0.0, _INF, low_open=True, high_open=True)
        check_range("buffer_size", self.buffer_size, 1, _INF, high_open=True)
        check_range("batch_size", self.batch_size, 1, _INF, high_open=True)
        check_range("noise_std", self.noise_std, 0.0, _INF, high_open=True)
        if self.discount is not None:
            if self.mode == "ddpg_paper":
                check_range("discount", self.discount, 0.0, 1.0, high_open=True)
            else:  # a bandit and a regression have no return to discount
                check_range("discount", self.discount, 0.0, 0.0)
        check_range("tau", self.tau, 0.0, 1.0, low_open=True)
        check_range("critic_weight_decay", self.critic_weight_decay, 0.0, _INF, high_open=True)
        check_range("ou_theta", self.ou_theta, 0.0, _INF, high_open=True)
        check_range("ou_sigma", self.ou_sigma, 0.0, _INF, high_open=True)
        # c * |label - pred| <= 2c must stay within [0, pi] for r to fall monotonically with error.
        check_range("reward_angle_scale", self.reward_angle_scale, 0.0, math.pi / 2, low_open=True)

    @property
    def effective_discount(self) -> float:
        if self.discount is not None:
            return self.discount
        return PAPER_DISCOUNT if self.mode == "ddpg_paper" else 0.0


@struct.dataclass
class GSPSample:
    """One stored GSP example (every mode stores the same fields; each uses what it needs)."""

    inputs: jax.Array  # (N,) float32 broadcasts P_t, 0 for failed robots
    label: jax.Array  # () float32 scaled heading change over tick t, about [-1, 1]
    prediction: jax.Array  # () float32 the prediction acted on at t (explored in ddpg_paper)
    next_inputs: jax.Array  # (N,) float32 broadcasts P_t+1 of the state reached
    terminated: jax.Array  # () bool, the episode ended at the goal: no bootstrap


@struct.dataclass
class GSPState:
    """Evolving state of the GSP predictor."""

    params: chex.ArrayTree  # {"actor"} (mse) or {"actor", "critic"} (ddpg modes)
    opt_state: chex.ArrayTree  # optax states, same keys as params
    buffer: ReplayState  # of GSPSample, capacity buffer_size
    step: jax.Array  # () int32 updates done
    target_params: chex.ArrayTree  # like params in ddpg_paper; {} otherwise
    noise: jax.Array  # (num_envs, 1) OU state in ddpg_paper; (num_envs, 0) otherwise


class GSP(NamedTuple):
    """Pure functions of the GSP predictor (jit- and vmap-able).

    Attributes:
        init: ``init(key, num_envs=1) -> GSPState``.
        predict: ``predict(state, inputs (B, N)) -> (B,)`` deterministic predictions in [-1, 1].
        act: ``act(key, state, inputs (num_envs, N)) -> (predictions (num_envs,), state)``, the
            predictions the robots see while training: explored in ddpg_paper, else ``predict``.
        reset_exploration: ``reset_exploration(state, done (num_envs,) bool) -> state``.
        add: ``add(state, sample: GSPSample (B, ...), mask (B,) bool) -> state``.
        update: ``update(key, state) -> (state, metrics)``, one step on a sampled batch.
    """

    init: Callable[..., "GSPState"]
    predict: Callable[["GSPState", jax.Array], jax.Array]
    act: Callable[[jax.Array, "GSPState", jax.Array], tuple[jax.Array, "GSPState"]]
    reset_exploration: Callable[["GSPState", jax.Array], "GSPState"]
    add: Callable[["GSPState", GSPSample, jax.Array], "GSPState"]
    update: Callable[[jax.Array, "GSPState"], tuple["GSPState", Metrics]]


def gsp_reward(label: jax.Array, pred: jax.Array, angle_scale: float = 1.0) -> jax.Array:
    """GSP reward ``-1 + cos(angle_scale * (label - pred))``, in [-2, 0], 0 when exact."""
    return -1.0 + jnp.cos(angle_scale * (label - pred))


def paper_ddpg_config(config: GSPConfig) -> DDPGConfig:
    """The DDPG hyperparameters of the ``"ddpg_paper"`` mode."""
    return DDPGConfig(
        # DDPGConfig wants gamma > 0; with discount 0 every GSP transition is stored as
        # terminal instead (see update), which is the same target.
        gamma=config.effective_discount or 1.0,
        actor_lr=config.actor_lr,
        critic_lr=config.critic_lr,
        tau=config.tau,
        critic_weight_decay=config.critic_weight_decay,
        buffer_size=config.buffer_size,
        batch_size=config.batch_size,
        hidden=config.hidden,
        exploration="ou",
        ou_theta=config.ou_theta,
        ou_sigma=config.ou_sigma,
    )


def make_gsp(config: GSPConfig, num_robots: int) -> GSP:
    """Builds the GSP predictor.

    Args:
        config: hyperparameters.
        num_robots: N, the number of broadcast inputs.

    Returns:
        A GSP of pure functions.
    """
    if config.mode == "ddpg_paper":
        return _make_paper_gsp(config, num_robots)
    return _make_one_step_gsp(config, num_robots)


def _example(num_robots: int) -> GSPSample:
    inputs = jnp.zeros((num_robots,), jnp.float32)
    zero = jnp.zeros((), jnp.float32)
    return GSPSample(inputs, zero, zero, inputs, jnp.zeros((), bool))


def _add(state: GSPState, sample: GSPSample, mask: jax.Array, num_robots: int) -> GSPState:
    chex.assert_shape([sample.inputs, sample.next_inputs], (None, num_robots))
    chex.assert_shape([sample.label, sample.prediction, sample.terminated, mask], (None,))
    sample = jax.tree.map(lambda x: x if x.dtype == jnp.bool_ else x.astype(jnp.float32), sample)
    return state.replace(buffer=replay_add(state.buffer, sample, mask))


def _prediction_mse(predict, state: GSPState, batch: GSPSample) -> jax.Array:
    """Error of `state`'s deterministic prediction on a batch: the metric every mode reports."""
    return jnp.mean(jnp.square(predict(state, batch.inputs) - batch.label))


def _make_one_step_gsp(config: GSPConfig, num_robots: int) -> GSP:
    """The ``"ddpg"`` bandit and the ``"mse"`` regression."""
    actor = Actor(action_dim=1, action_bound=1.0, hidden=config.hidden)
    critic = Critic(hidden=config.hidden)
    ddpg_mode = config.mode == "ddpg"
    if ddpg_mode:
        opts = {"actor": optax.adam(config.actor_lr), "critic": optax.adam(config.critic_lr)}
    else:
        opts = {"actor": optax.adam(config.lr)}

    def init(key: jax.Array, num_envs: int = 1) -> GSPState:
        key_actor, key_critic = jax.random.split(key)
        inputs = jnp.zeros((num_robots,), jnp.float32)
        params = {"actor": actor.init(key_actor, inputs)}
        if ddpg_mode:
            params["critic"] = critic.init(key_critic, inputs, jnp.zeros((1,), jnp.float32))
        return GSPState(
            params=params,
            opt_state={k: opts[k].init(params[k]) for k in params},
            buffer=replay_init(_example(num_robots), config.buffer_size),
            step=jnp.zeros((), jnp.int32),
            target_params={},
            noise=jnp.zeros((num_envs, 0), jnp.float32),
        )

    def predict_with(actor_params, inputs: jax.Array) -> jax.Array:
        return actor.apply(actor_params, inputs)[..., 0]

    def predict(state: GSPState, inputs: jax.Array) -> jax.Array:
        chex.assert_shape(inputs, (None, num_robots))
        return predict_with(state.params["actor"], inputs)

    def act(key: jax.Array, state: GSPState, inputs: jax.Array):
        del key  # the bandit explores at update time, the regression not at all
        return predict(state, inputs), state

    def reset_exploration(state: GSPState, done: jax.Array) -> GSPState:
        del done
        return state

    def mse_loss(params, batch: GSPSample):
        pred = predict_with(params["actor"], batch.inputs)
        return jnp.mean(jnp.square(pred - batch.label))

    def critic_loss(critic_params, pred_explored, batch: GSPSample):
        reward = gsp_reward(batch.label, pred_explored, config.reward_angle_scale)
        q = critic.apply(critic_params, batch.inputs, pred_explored[:, None])
        # discount 0: the target is the one-step reward (no bootstrap, no target network).
        return jnp.mean(jnp.square(q - reward)), jnp.mean(reward)

    def actor_loss(actor_params, critic_params, batch: GSPSample):
        pred = actor.apply(actor_params, batch.inputs)
        return -jnp.mean(critic.apply(critic_params, batch.inputs, pred))

    def step_opt(name, grads, state_params, opt_state):
        updates, new_opt = opts[name].update(grads, opt_state[name], state_params[name])
        return optax.apply_updates(state_params[name], updates), new_opt

    def update(key: jax.Array, state: GSPState) -> tuple[GSPState, Metrics]:
        key_sample, key_noise = jax.random.split(key)
        batch = replay_sample(key_sample, state.buffer, config.batch_size)
        params, opt_state = dict(state.params), dict(state.opt_state)
        if ddpg_mode:
            pred = predict_with(params["actor"], batch.inputs)
            noise = config.noise_std * jax.random.normal(key_noise, pred.shape)
            pred_explored = jax.lax.stop_gradient(jnp.clip(pred + noise, -1.0, 1.0))
            (c_loss, reward_mean), grads = jax.value_and_grad(critic_loss, has_aux=True)(
                params["critic"], pred_explored, batch
            )
            params["critic"], opt_state["critic"] = step_opt("critic", grads, params, opt_state)
            a_loss, grads = jax.value_and_grad(actor_loss)(params["actor"], params["critic"], batch)
            params["actor"], opt_state["actor"] = step_opt("actor", grads, params, opt_state)
            metrics = {"critic_loss": c_loss, "actor_loss": a_loss, "reward_mean": reward_mean}
        else:
            loss, grads = jax.value_and_grad(mse_loss)(params, batch)
            params["actor"], opt_state["actor"] = step_opt(
                "actor", grads["actor"], params, opt_state
            )
            metrics = {"mse_loss": loss}
        # Error of the (pre-update) deterministic prediction, comparable across modes.
        metrics["prediction_mse"] = _prediction_mse(predict, state, batch)
        new_state = state.replace(params=params, opt_state=opt_state, step=state.step + 1)
        return new_state, metrics

    return GSP(
        init=init,
        predict=predict,
        act=act,
        reset_exploration=reset_exploration,
        add=functools.partial(_add, num_robots=num_robots),
        update=update,
    )


def _make_paper_gsp(config: GSPConfig, num_robots: int) -> GSP:
    """The paper's Algorithm 2: the policy's own DDPG learner, with P as observation and the
    prediction as its one-dimensional action in [-1, 1]."""
    ddpg = make_ddpg(paper_ddpg_config(config), num_robots, action_dim=1, action_bound=1.0)
    discount = config.effective_discount

    def as_learner(state: GSPState) -> LearnerState:
        return LearnerState(
            state.params, state.target_params, state.opt_state, state.step, state.noise
        )

    def from_learner(state: GSPState, learner: LearnerState) -> GSPState:
        return state.replace(
            params=learner.params,
            target_params=learner.target_params,
            opt_state=learner.opt_state,
            step=learner.step,
            noise=learner.noise,
        )

    def init(key: jax.Array, num_envs: int = 1) -> GSPState:
        learner = ddpg.init(key, jnp.zeros((num_robots,), jnp.float32), num_envs)
        return GSPState(
            params=learner.params,
            opt_state=learner.opt_state,
            buffer=replay_init(_example(num_robots), config.buffer_size),
            step=learner.step,
            target_params=learner.target_params,
            noise=learner.noise,
        )

    def predict(state: GSPState, inputs: jax.Array) -> jax.Array:
        chex.assert_shape(inputs, (None, num_robots))
        return ddpg.policy(as_learner(state), inputs)[..., 0]

    def act(key: jax.Array, state: GSPState, inputs: jax.Array):
        chex.assert_shape(inputs, (state.noise.shape[0], num_robots))
        prediction, learner = ddpg.act(key, as_learner(state), inputs, True)
        return prediction[..., 0], from_learner(state, learner)

    def reset_exploration(state: GSPState, done: jax.Array) -> GSPState:
        return from_learner(state, ddpg.reset_exploration(as_learner(state), done))

    def update(key: jax.Array, state: GSPState) -> tuple[GSPState, Metrics]:
        key_sample, key_update = jax.random.split(key)
        batch = replay_sample(key_sample, state.buffer, config.batch_size)
        transitions = Transition(
            obs=batch.inputs,
            action=batch.prediction[:, None],
            reward=gsp_reward(batch.label, batch.prediction, config.reward_angle_scale),
            next_obs=batch.next_inputs,
            # discount 0 is a bandit: no bootstrap whatever the episode did
            terminated=batch.terminated | (discount == 0.0),
            num_steps=jnp.ones(batch.label.shape, jnp.int32),
        )
        learner, ddpg_metrics = ddpg.update(key_update, as_learner(state), transitions)
        metrics = {
            "critic_loss": ddpg_metrics["critic_loss"],
            "actor_loss": ddpg_metrics["actor_loss"],
            "reward_mean": jnp.mean(transitions.reward),
            "prediction_mse": _prediction_mse(predict, state, batch),
        }
        return from_learner(state, learner), metrics

    return GSP(
        init=init,
        predict=predict,
        act=act,
        reset_exploration=reset_exploration,
        add=functools.partial(_add, num_robots=num_robots),
        update=update,
    )
