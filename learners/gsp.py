"""Global State Prediction (GSP) network: predicts the aggregate's heading change.

Each robot broadcasts a scalar; a GSP network maps the N broadcasts P (a failed robot's entry is
0) to one prediction in [-1, 1] of the (pre-scaled) heading change of the transported object.

Modes:
    ``"ddpg"`` (paper): the prediction is an action of a one-step bandit. The actor Omega(P)
        outputs the prediction (tanh), the critic Q(P, pred) regresses the reward
        ``r = -1 + cos(reward_angle_scale * (label - pred))`` of an explored prediction, and the
        actor maximises Q(P, Omega(P)).
    ``"mse"``: Omega(P) is regressed directly on the label with a mean squared error.

Choice: the buffer stores (inputs, label) only. The explored prediction
``clip(Omega(P) + N(0, noise_std), -1, 1)`` and its reward are drawn at update time. For a
one-step bandit whose reward is a known function of (label, prediction) this gives the critic the
same kind of samples as storing the prediction made when acting, from the current rather than
a past actor, and keeps ``add`` free of a key.
"""

import dataclasses
import math
from collections.abc import Callable
from typing import NamedTuple

import chex
import jax
import jax.numpy as jnp
import optax
from flax import struct

from .base import Metrics, check_choice, check_hidden, check_range
from .networks import DDPG_HIDDEN, Actor, Critic
from .replay import ReplayState, replay_add, replay_init, replay_sample

_INF = float("inf")


@dataclasses.dataclass(frozen=True)
class GSPConfig:
    """GSP hyperparameters.

    Attributes:
        mode: ``"ddpg"`` (paper) or ``"mse"``.
        hidden: hidden widths of the actor and (ddpg mode) the critic.
        actor_lr: Adam learning rate of the actor in ddpg mode.
        critic_lr: Adam learning rate of the critic in ddpg mode.
        lr: Adam learning rate in mse mode.
        buffer_size: capacity of the GSP replay buffer.
        batch_size: samples per update.
        noise_std: std of the exploration noise on predictions in ddpg mode.
        discount: must be 0.0: the label at time t does not depend on later predictions, so the
            return is the one-step reward.
        reward_angle_scale: c in ``r = -1 + cos(c * (label - pred))``. With labels and
            predictions in [-1, 1] the error is at most 2, so c in (0, pi/2] keeps r monotone in
            |label - pred|; c = 1 (default) is the formula as written, c = pi/2 maps the largest
            error 2 to r = -2.
    """

    mode: str = "ddpg"
    hidden: tuple[int, ...] = DDPG_HIDDEN
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    lr: float = 1e-3
    buffer_size: int = 100_000
    batch_size: int = 100
    noise_std: float = 0.1
    discount: float = 0.0
    reward_angle_scale: float = 1.0

    def __post_init__(self):
        check_choice("mode", self.mode, ("ddpg", "mse"))
        check_hidden("hidden", self.hidden)
        check_range("actor_lr", self.actor_lr, 0.0, _INF, low_open=True, high_open=True)
        check_range("critic_lr", self.critic_lr, 0.0, _INF, low_open=True, high_open=True)
        check_range("lr", self.lr, 0.0, _INF, low_open=True, high_open=True)
        check_range("buffer_size", self.buffer_size, 1, _INF, high_open=True)
        check_range("batch_size", self.batch_size, 1, _INF, high_open=True)
        check_range("noise_std", self.noise_std, 0.0, _INF, high_open=True)
        check_range("discount", self.discount, 0.0, 0.0)
        # c * |label - pred| <= 2c must stay within [0, pi] for r to fall monotonically with error.
        check_range("reward_angle_scale", self.reward_angle_scale, 0.0, math.pi / 2, low_open=True)


@struct.dataclass
class GSPSample:
    """One stored GSP example."""

    inputs: jax.Array  # (N,) float32 broadcasts, 0 for failed robots
    label: jax.Array  # () float32 scaled heading change, about [-1, 1]


@struct.dataclass
class GSPState:
    """Evolving state of the GSP predictor."""

    params: chex.ArrayTree  # {"actor"} (mse) or {"actor", "critic"} (ddpg)
    opt_state: chex.ArrayTree  # optax states, same keys as params
    buffer: ReplayState  # of GSPSample, capacity buffer_size
    step: jax.Array  # () int32 updates done


class GSP(NamedTuple):
    """Pure functions of the GSP predictor (jit- and vmap-able).

    Attributes:
        init: ``init(key) -> GSPState``.
        predict: ``predict(state, inputs (B, N)) -> (B,)`` deterministic predictions in [-1, 1].
        add: ``add(state, inputs (B, N), label (B,), mask (B,) bool) -> state``.
        update: ``update(key, state) -> (state, metrics)``, one step on a sampled batch.
    """

    init: Callable[[jax.Array], "GSPState"]
    predict: Callable[["GSPState", jax.Array], jax.Array]
    add: Callable[["GSPState", jax.Array, jax.Array, jax.Array], "GSPState"]
    update: Callable[[jax.Array, "GSPState"], tuple["GSPState", Metrics]]


def gsp_reward(label: jax.Array, pred: jax.Array, angle_scale: float = 1.0) -> jax.Array:
    """GSP reward ``-1 + cos(angle_scale * (label - pred))``, in [-2, 0], 0 when exact."""
    return -1.0 + jnp.cos(angle_scale * (label - pred))


def make_gsp(config: GSPConfig, num_robots: int) -> GSP:
    """Builds the GSP predictor.

    Args:
        config: hyperparameters.
        num_robots: N, the number of broadcast inputs.

    Returns:
        A GSP of pure functions.
    """
    actor = Actor(action_dim=1, action_bound=1.0, hidden=config.hidden)
    critic = Critic(hidden=config.hidden)
    ddpg_mode = config.mode == "ddpg"
    if ddpg_mode:
        opts = {"actor": optax.adam(config.actor_lr), "critic": optax.adam(config.critic_lr)}
    else:
        opts = {"actor": optax.adam(config.lr)}

    def init(key: jax.Array) -> GSPState:
        key_actor, key_critic = jax.random.split(key)
        inputs = jnp.zeros((num_robots,), jnp.float32)
        params = {"actor": actor.init(key_actor, inputs)}
        if ddpg_mode:
            params["critic"] = critic.init(key_critic, inputs, jnp.zeros((1,), jnp.float32))
        example = GSPSample(inputs=inputs, label=jnp.zeros((), jnp.float32))
        return GSPState(
            params=params,
            opt_state={k: opts[k].init(params[k]) for k in params},
            buffer=replay_init(example, config.buffer_size),
            step=jnp.zeros((), jnp.int32),
        )

    def predict_with(actor_params, inputs: jax.Array) -> jax.Array:
        return actor.apply(actor_params, inputs)[..., 0]

    def predict(state: GSPState, inputs: jax.Array) -> jax.Array:
        chex.assert_shape(inputs, (None, num_robots))
        return predict_with(state.params["actor"], inputs)

    def add(state: GSPState, inputs: jax.Array, label: jax.Array, mask: jax.Array) -> GSPState:
        chex.assert_shape(inputs, (None, num_robots))
        chex.assert_shape([label, mask], (inputs.shape[0],))
        batch = GSPSample(inputs=inputs.astype(jnp.float32), label=label.astype(jnp.float32))
        return state.replace(buffer=replay_add(state.buffer, batch, mask))

    def mse_loss(params, batch: GSPSample):
        pred = predict_with(params["actor"], batch.inputs)
        return jnp.mean(jnp.square(pred - batch.label))

    def critic_loss(critic_params, pred_explored, batch: GSPSample):
        reward = gsp_reward(batch.label, pred_explored, config.reward_angle_scale)
        q = critic.apply(critic_params, batch.inputs, pred_explored[:, None])
        # discount == 0: the target is the one-step reward (no bootstrap, no target network).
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
        pred_error = predict_with(state.params["actor"], batch.inputs) - batch.label
        metrics["prediction_mse"] = jnp.mean(jnp.square(pred_error))
        new_state = state.replace(params=params, opt_state=opt_state, step=state.step + 1)
        return new_state, metrics

    return GSP(init=init, predict=predict, add=add, update=update)
