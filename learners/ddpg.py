"""DDPG and TD3 (one module; TD3 = twin critics + target policy smoothing + delayed updates).

Critics are stored as one parameter pytree with a leading axis of size ``num_critics`` (1 for
DDPG, 2 for TD3) and applied with ``jax.vmap``, so both algorithms run the same code; the TD
target takes the minimum over that axis, which is the identity for a single critic.
"""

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
from .dqn import make_optimizer
from .exploration import gaussian_noise, ou_init, ou_reset, ou_step
from .losses import (
    LOSS_KINDS,
    categorical_projection,
    categorical_td_loss,
    expected_return,
    td_error,
    td_loss,
)
from .networks import DDPG_HIDDEN, Actor, Critic
from .replay import Transition

_INF = float("inf")


@dataclasses.dataclass(frozen=True)
class DDPGConfig:
    """DDPG/TD3 hyperparameters; defaults are Lillicrap et al. (2016) DDPG.

    Noise magnitudes (``ou_sigma``, ``gaussian_std``, ``target_noise``, ``target_noise_clip``)
    are in units of the action bound: the noise added to an action is ``bound * noise``.

    Attributes:
        gamma: discount per environment step, in (0, 1].
        actor_lr: Adam learning rate of the actor.
        critic_lr: Adam learning rate of the critic(s).
        tau: Polyak rate of the soft target updates.
        critic_weight_decay: L2 coefficient on critic kernels, added to the critic loss as
            ``wd * 0.5 * sum(w**2)`` (Lillicrap; equals PyTorch Adam ``weight_decay=wd``).
        buffer_size: replay capacity (used by the training loop).
        batch_size: transitions per learning iteration (used by the training loop); Lillicrap
            used 64, the paper 100.
        hidden: hidden layer widths of actor and critic.
        exploration: ``"ou"`` (Ornstein-Uhlenbeck) or ``"gaussian"`` action noise.
        ou_theta: OU mean reversion.
        ou_sigma: OU diffusion (units of the bound).
        gaussian_std: Gaussian exploration std (units of the bound).
        loss: critic loss kind, see ``losses.td_loss``.
        max_grad_norm: global-norm gradient clipping for both nets; None disables it.
        lr_anneal_steps: updates over which both learning rates fall linearly to a tenth;
            None keeps them constant (the paper).
        lr_anneal: whether the training loop sets ``lr_anneal_steps`` to the run's updates;
            None follows the run's own ``lr_anneal`` (a per-algorithm choice of a preset).
        twin_critics: TD3 clipped double-Q (min of two critics in the target).
        policy_delay: critic updates per actor/target update (TD3: 2).
        target_smoothing: TD3 target policy smoothing.
        target_noise: std of the smoothing noise (units of the bound).
        target_noise_clip: clip of the smoothing noise (units of the bound).
        critic_layer_norm: LayerNorm in the critics' hidden layers (not in the paper).
        critic_atoms: 1 for a critic that outputs Q (the paper); more for a distributional
            critic (C51, as FastTD3 uses) over that many returns evenly spaced from
            ``critic_v_min`` to ``critic_v_max``, trained by cross-entropy to the projected
            target distribution (``loss`` then does not apply); the actor and the twin
            minimum use its expected return.
        critic_v_min: the lowest return of a distributional critic's support. The defaults
            suit the "push" reward, at most 0 a tick: a robot stuck for a whole episode
            returns about -100 to -200 at gamma 0.99; targets past either end are clipped.
        critic_v_max: the highest return of a distributional critic's support.
        actor_preactivation_penalty: coefficient c of ``c * mean(u**2)`` added to the actor's
            loss, u the pre-tanh output (0: none, the paper). Near the bound tanh passes
            almost no gradient (under 2e-3 of its slope at zero within 1e-3 of the bound, none
            once it rounds to the bound): an actor held there, and exploring only there because
            its noise is clipped to the bound, barely hears its critic (a TD3-GSP seed with 8
            robots held every action within 1e-3 of the bound, (+1, -1), every robot spinning
            in place: benchmarks/results/saturation/). The penalty's gradient grows with u and
            does not pass through tanh; where tanh is not saturated, the critic's gradient is
            far larger at a small c.
        actor_preactivation_margin: with m > 0 the penalty is ``c * mean(relu(|u| - m)**2)``:
            it acts only where the action is within ``1 - tanh(m)`` of the bound (m = 3: the
            last 0.5%) and leaves the gradient of an actor inside that exactly as it is. At 0
            (the default) it is ``c * mean(u**2)``, which also pulls healthy actors inwards
            (it cost two learning TD3-GSP seeds 2.5 and 11.9 points: benchmarks/README.md).
    """

    gamma: float = 0.99
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    tau: float = 1e-3
    critic_weight_decay: float = 1e-2
    buffer_size: int = 1_000_000
    batch_size: int = 100
    hidden: tuple[int, ...] = DDPG_HIDDEN
    exploration: str = "ou"
    ou_theta: float = 0.15
    ou_sigma: float = 0.2
    gaussian_std: float = 0.1
    loss: str = "mse"
    max_grad_norm: float | None = None
    lr_anneal_steps: int | None = None
    lr_anneal: bool | None = None
    twin_critics: bool = False
    policy_delay: int = 1
    target_smoothing: bool = False
    target_noise: float = 0.2
    target_noise_clip: float = 0.5
    critic_layer_norm: bool = False
    critic_atoms: int = 1
    critic_v_min: float = -150.0
    critic_v_max: float = 10.0
    actor_preactivation_penalty: float = 0.0
    actor_preactivation_margin: float = 0.0

    def __post_init__(self):
        check_range("gamma", self.gamma, 0.0, 1.0, low_open=True)
        check_range("actor_lr", self.actor_lr, 0.0, _INF, low_open=True, high_open=True)
        check_range("critic_lr", self.critic_lr, 0.0, _INF, low_open=True, high_open=True)
        check_range("tau", self.tau, 0.0, 1.0, low_open=True)
        check_range("critic_weight_decay", self.critic_weight_decay, 0.0, _INF, high_open=True)
        check_range("buffer_size", self.buffer_size, 1, _INF, high_open=True)
        check_range("batch_size", self.batch_size, 1, _INF, high_open=True)
        check_hidden("hidden", self.hidden)
        check_choice("exploration", self.exploration, ("ou", "gaussian"))
        check_range("ou_theta", self.ou_theta, 0.0, _INF, high_open=True)
        check_range("ou_sigma", self.ou_sigma, 0.0, _INF, high_open=True)
        check_range("gaussian_std", self.gaussian_std, 0.0, _INF, high_open=True)
        check_choice("loss", self.loss, LOSS_KINDS)
        if self.max_grad_norm is not None:
            check_range("max_grad_norm", self.max_grad_norm, 0.0, _INF, low_open=True)
        if self.lr_anneal_steps is not None and (
            not isinstance(self.lr_anneal_steps, int) or self.lr_anneal_steps < 1
        ):
            raise ValueError(
                f"lr_anneal_steps={self.lr_anneal_steps!r} is out of range; allowed None or >= 1"
            )
        check_choice("lr_anneal", self.lr_anneal, (None, False, True))
        check_choice("twin_critics", self.twin_critics, (False, True))
        check_range("policy_delay", self.policy_delay, 1, _INF, high_open=True)
        if not isinstance(self.policy_delay, int):
            raise ValueError(f"policy_delay={self.policy_delay!r} must be an int >= 1")
        check_choice("target_smoothing", self.target_smoothing, (False, True))
        check_range("target_noise", self.target_noise, 0.0, _INF, high_open=True)
        check_range("target_noise_clip", self.target_noise_clip, 0.0, _INF, high_open=True)
        check_choice("critic_layer_norm", self.critic_layer_norm, (False, True))
        if not isinstance(self.critic_atoms, int) or self.critic_atoms < 1:
            raise ValueError(f"critic_atoms={self.critic_atoms!r} must be an int >= 1")
        check_range(
            "actor_preactivation_penalty",
            self.actor_preactivation_penalty,
            0.0,
            _INF,
            high_open=True,
        )
        check_range(
            "actor_preactivation_margin", self.actor_preactivation_margin, 0.0, _INF, high_open=True
        )
        if self.actor_preactivation_margin and not self.actor_preactivation_penalty:
            raise ValueError(
                f"actor_preactivation_margin={self.actor_preactivation_margin!r} shapes a penalty "
                "that is off; allowed only with actor_preactivation_penalty > 0"
            )
        if not self.critic_v_min < self.critic_v_max:
            raise ValueError(
                f"critic_v_min={self.critic_v_min!r} must be below "
                f"critic_v_max={self.critic_v_max!r}"
            )


def td3_config(**overrides) -> DDPGConfig:
    """TD3 (Fujimoto et al., 2018): twin critics, policy delay 2, target smoothing on.

    Args:
        **overrides: any DDPGConfig field.

    Returns:
        The DDPGConfig.
    """
    fields = {"twin_critics": True, "policy_delay": 2, "target_smoothing": True}
    fields.update(overrides)
    return DDPGConfig(**fields)


def _l2_kernels(params) -> jax.Array:
    """0.5 * sum of squared Dense kernels (biases are not decayed)."""
    leaves = jax.tree_util.tree_leaves_with_path(params)
    total = jnp.zeros((), jnp.float32)
    for path, leaf in leaves:
        if getattr(path[-1], "key", None) == "kernel":
            total = total + 0.5 * jnp.sum(jnp.square(leaf))
    return total


def smoothed_target_action(
    key: jax.Array, action: jax.Array, bound: float, noise: float, noise_clip: float
) -> jax.Array:
    """TD3's target policy smoothing: ``clip(a + clip(eps, -c, c), -bound, bound)``.

    ``eps ~ N(0, (noise * bound)^2)`` and ``c = noise_clip * bound``: noise in units of the bound.
    """
    clip = noise_clip * bound
    eps = jnp.clip(gaussian_noise(key, action.shape, noise * bound), -clip, clip)
    return jnp.clip(action + eps, -bound, bound)


def twin_target(q_t: jax.Array) -> jax.Array:
    """Clipped double Q: the minimum over the leading critic axis (the identity for one)."""
    return jnp.min(q_t, axis=0)


def make_optimizers(config: DDPGConfig):
    """(actor, critic) optimizers. The actor steps once per policy_delay critic updates and its
    schedule counts only its own steps, so it anneals over that many: both learning rates reach
    a tenth together at the end of ``lr_anneal_steps`` learning iterations."""
    actor_steps = config.lr_anneal_steps
    if actor_steps is not None:
        actor_steps = -(-actor_steps // config.policy_delay)
    return (
        make_optimizer(config.actor_lr, config.max_grad_norm, actor_steps),
        make_optimizer(config.critic_lr, config.max_grad_norm, config.lr_anneal_steps),
    )


def make_ddpg(
    config: DDPGConfig, obs_dim: int, action_dim: int = 2, action_bound: float = 0.1
) -> Learner:
    """Builds the DDPG learner (TD3 when the config says so, see ``td3_config``).

    Args:
        config: hyperparameters.
        obs_dim: D, observation size.
        action_dim: A, action size.
        action_bound: actions lie in [-action_bound, action_bound].

    Returns:
        A Learner; actions are float32 (num_actors, A).
    """
    actor = Actor(action_dim=action_dim, action_bound=action_bound, hidden=config.hidden)
    actor_preactivation = actor.clone(squash=False)
    critic = Critic(
        hidden=config.hidden, layer_norm=config.critic_layer_norm, atoms=config.critic_atoms
    )
    num_critics = 2 if config.twin_critics else 1
    actor_opt, critic_opt = make_optimizers(config)
    # Critic params carry a leading (num_critics,) axis on every leaf.
    critics_apply = jax.vmap(critic.apply, in_axes=(0, None, None))
    distributional = config.critic_atoms > 1
    support = jnp.linspace(config.critic_v_min, config.critic_v_max, config.critic_atoms)

    def critic_value(critic_out):
        """Q from a critic's output: itself, or a distributional critic's mean return."""
        if not distributional:
            return critic_out
        return expected_return(critic_out, support)

    def init(key: jax.Array, obs_example: jax.Array, num_actors: int) -> LearnerState:
        assert obs_example.shape == (obs_dim,), f"obs_example {obs_example.shape} != ({obs_dim},)"
        key_actor, key_critic = jax.random.split(key)
        obs = obs_example.astype(jnp.float32)
        action = jnp.zeros((action_dim,), jnp.float32)
        actor_params = actor.init(key_actor, obs)
        critic_keys = jax.random.split(key_critic, num_critics)
        critic_params = jax.vmap(critic.init, in_axes=(0, None, None))(critic_keys, obs, action)
        params = {"actor": actor_params, "critic": critic_params}
        return LearnerState(
            params=params,
            target_params=params,
            opt_state={
                "actor": actor_opt.init(actor_params),
                "critic": critic_opt.init(critic_params),
            },
            step=jnp.zeros((), jnp.int32),
            noise=ou_init(num_actors, action_dim),
        )

    def policy(state: LearnerState, obs: jax.Array) -> jax.Array:
        return actor.apply(state.params["actor"], obs)

    def act(
        key: jax.Array, state: LearnerState, obs: jax.Array, explore: bool
    ) -> tuple[jax.Array, LearnerState]:
        mu = policy(state, obs)
        if not explore:
            return mu, state
        if config.exploration == "ou":
            noise = ou_step(key, state.noise, config.ou_theta, config.ou_sigma)
            state = state.replace(noise=noise)
        else:
            noise = gaussian_noise(key, mu.shape, config.gaussian_std)
        action = jnp.clip(mu + action_bound * noise, -action_bound, action_bound)
        return action, state

    def reset_exploration(state: LearnerState, mask: jax.Array) -> LearnerState:
        return state.replace(noise=ou_reset(state.noise, mask))

    def critic_loss_fn(critic_params, key, target_params, batch: Transition):
        a_t = actor.apply(target_params["actor"], batch.next_obs)
        if config.target_smoothing:
            a_t = smoothed_target_action(
                key, a_t, action_bound, config.target_noise, config.target_noise_clip
            )
        out_t = critics_apply(target_params["critic"], batch.next_obs, a_t)
        out_tm1 = critics_apply(critic_params, batch.obs, batch.action)
        q_t_each = critic_value(out_t)  # (num_critics, B)
        q_t = twin_target(q_t_each)  # (B,)
        q_tm1 = critic_value(out_tm1)  # (num_critics, B)
        discount_t = bootstrap_discount(config.gamma, batch)
        td = td_error(q_tm1, batch.reward, discount_t, q_t)  # (num_critics, B)
        if distributional:
            # Clipped double Q for distributions: each transition bootstraps from the target
            # critic whose expected return is the lower.
            lower = jnp.argmin(q_t_each, axis=0)  # (B,)
            probs_t = jnp.take_along_axis(jax.nn.softmax(out_t, axis=-1), lower[None, :, None], 0)
            target = categorical_projection(support, probs_t[0], batch.reward, discount_t)
            loss = categorical_td_loss(out_tm1, target[None])
        else:
            loss = td_loss(td, config.loss)
        td_part = num_critics * loss  # sum over critics of per-critic means
        l2 = config.critic_weight_decay * _l2_kernels(critic_params)
        return td_part + l2, {"q_mean": jnp.mean(q_tm1[0]), "td_abs_mean": jnp.mean(jnp.abs(td))}

    def actor_loss_fn(actor_params, critic_params, batch: Transition):
        u = actor_preactivation.apply(actor_params, batch.obs)  # (B, A)
        a = jnp.tanh(u) * action_bound
        q0 = critic.apply(jax.tree.map(lambda x: x[0], critic_params), batch.obs, a)
        loss = -jnp.mean(critic_value(q0))
        if config.actor_preactivation_penalty:  # a Python float: 0 adds nothing to the program
            margin = config.actor_preactivation_margin
            excess = jnp.maximum(jnp.abs(u) - margin, 0.0) if margin else u
            loss = loss + config.actor_preactivation_penalty * jnp.mean(jnp.square(excess))
        return loss

    def update_actor_and_targets(operand):
        params, target_params, actor_opt_state, batch = operand
        actor_loss, grads = jax.value_and_grad(actor_loss_fn)(
            params["actor"], params["critic"], batch
        )
        updates, actor_opt_state = actor_opt.update(grads, actor_opt_state, params["actor"])
        params = {**params, "actor": optax.apply_updates(params["actor"], updates)}
        target_params = optax.incremental_update(params, target_params, config.tau)
        return params, target_params, actor_opt_state, actor_loss

    def skip_actor(operand):
        params, target_params, actor_opt_state, _ = operand
        return params, target_params, actor_opt_state, jnp.zeros((), jnp.float32)

    def update(
        key: jax.Array, state: LearnerState, batch: Transition
    ) -> tuple[LearnerState, Metrics]:
        params, opt_state = state.params, state.opt_state
        (critic_loss, aux), grads = jax.value_and_grad(critic_loss_fn, has_aux=True)(
            params["critic"], key, state.target_params, batch
        )
        updates, critic_opt_state = critic_opt.update(grads, opt_state["critic"], params["critic"])
        params = {**params, "critic": optax.apply_updates(params["critic"], updates)}
        step = state.step + 1
        # Actor and targets move every policy_delay-th iteration (every one for DDPG).
        do_actor = step % config.policy_delay == 0
        params, target_params, actor_opt_state, actor_loss = jax.lax.cond(
            do_actor,
            update_actor_and_targets,
            skip_actor,
            (params, state.target_params, opt_state["actor"], batch),
        )
        new_state = state.replace(
            params=params,
            target_params=target_params,
            opt_state={"actor": actor_opt_state, "critic": critic_opt_state},
            step=step,
        )
        metrics = {
            "critic_loss": critic_loss,
            "actor_loss": actor_loss,
            "actor_updated": do_actor,
            "critic_grad_norm": global_norm(grads),
            **aux,
        }
        return new_state, metrics

    return Learner(
        init=init, act=act, reset_exploration=reset_exploration, update=update, policy=policy
    )
