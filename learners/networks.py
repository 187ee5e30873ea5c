"""Flax networks shared by the learners: MLP, Q-network, deterministic actor, critic."""

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

DQN_HIDDEN = (64, 128)
DDPG_HIDDEN = (400, 300)
# Lillicrap et al. (2016) initialise the last layer of actor and critic in [-3e-3, 3e-3] so that
# initial actions and Q values are near zero and the tanh of the actor is not saturated.
LILLICRAP_FINAL_INIT = 3e-3


def _uniform(scale: float):
    def init(key, shape, dtype=jnp.float32):
        return jax.random.uniform(key, shape, dtype, -scale, scale)

    return init


def _hidden_layers(x: jax.Array, hidden: Sequence[int], layer_norm: bool) -> jax.Array:
    """Dense, LayerNorm if asked, ReLU, for each width; called inside a compact module, whose
    scope the layers join (Dense_0, LayerNorm_0, ...)."""
    for width in hidden:
        x = nn.Dense(width)(x)
        if layer_norm:
            x = nn.LayerNorm()(x)
        x = nn.relu(x)
    return x


class MLP(nn.Module):
    """ReLU multilayer perceptron with a linear output layer.

    Attributes:
        hidden: widths of the hidden layers.
        out: width of the output layer.
        out_init_scale: if set, the output layer's weights and biases are drawn from
            U(-out_init_scale, out_init_scale); otherwise flax defaults (lecun normal, zero bias).
        layer_norm: LayerNorm between each hidden Dense and its ReLU (PQN, CrossQ and FastTD3
            rely on it to keep bootstrapped targets from drifting).
    """

    hidden: Sequence[int]
    out: int
    out_init_scale: float | None = None
    layer_norm: bool = False

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        """Maps (..., D) to (..., out)."""
        x = _hidden_layers(x, self.hidden, self.layer_norm)
        if self.out_init_scale is None:
            return nn.Dense(self.out)(x)
        init = _uniform(self.out_init_scale)
        return nn.Dense(self.out, kernel_init=init, bias_init=init)(x)


class QNetwork(nn.Module):
    """Discrete-action Q network: obs (..., D) -> Q values (..., num_actions).

    With ``dueling`` (Wang et al. 2016; not in the paper) the last hidden layer feeds two heads,
    a state value V (..., 1) and advantages A (..., num_actions), and Q = V + A - mean(A): every
    update moves V, so the value of a state is learnt from whichever action was taken in it.

    With ``members`` > 1 (not in the paper) it is that many such networks, each with its own
    params (one tree with a leading members axis): obs (..., D) -> (members, ..., num_actions).

    With ``atoms`` > 1 (C51, Bellemare et al. 2017; not in the paper) each action's output is
    the logits of a distribution over that many fixed returns: (..., num_actions, atoms); a
    dueling network then adds the value's logits to the advantages' as Rainbow does.
    """

    num_actions: int
    hidden: Sequence[int] = DQN_HIDDEN
    layer_norm: bool = False
    dueling: bool = False
    members: int = 1
    atoms: int = 1

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        if self.members > 1:
            ensemble = nn.vmap(
                QNetwork,
                variable_axes={"params": 0},
                split_rngs={"params": True},
                in_axes=None,
                out_axes=0,
                axis_size=self.members,
            )
            shape = (self.num_actions, tuple(self.hidden), self.layer_norm, self.dueling)
            return ensemble(*shape, atoms=self.atoms, name="members")(obs)

        def per_action(x):
            """(..., A * atoms) -> (..., A, atoms); one atom keeps the plain (..., A)."""
            return x if self.atoms == 1 else x.reshape(*x.shape[:-1], -1, self.atoms)

        width = self.num_actions * self.atoms
        if not self.dueling:
            return per_action(MLP(tuple(self.hidden), width, layer_norm=self.layer_norm)(obs))
        features = _hidden_layers(obs, self.hidden, self.layer_norm)
        value = per_action(nn.Dense(self.atoms, name="value")(features))
        advantage = per_action(nn.Dense(width, name="advantage")(features))
        action_axis = -1 if self.atoms == 1 else -2
        return value + advantage - advantage.mean(axis=action_axis, keepdims=True)


class Actor(nn.Module):
    """Deterministic policy: obs (..., D) -> action (..., action_dim) in [-bound, bound].

    With ``squash=False`` the same parameters give the pre-activation (..., action_dim) whose
    ``tanh(.) * bound`` is the action (``clone(squash=False)``), for a penalty on it.
    """

    action_dim: int
    action_bound: float
    hidden: Sequence[int] = DDPG_HIDDEN
    out_init_scale: float | None = LILLICRAP_FINAL_INIT
    squash: bool = True

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        x = MLP(tuple(self.hidden), self.action_dim, self.out_init_scale)(obs)
        return jnp.tanh(x) * self.action_bound if self.squash else x


class Critic(nn.Module):
    """State-action value: (obs (..., D), action (..., A)) -> Q (...,), or with ``atoms`` > 1
    the logits (..., atoms) of a distribution of returns over that many fixed values."""

    hidden: Sequence[int] = DDPG_HIDDEN
    out_init_scale: float | None = LILLICRAP_FINAL_INIT
    layer_norm: bool = False
    atoms: int = 1

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        x = jnp.concatenate([obs, action], axis=-1)
        out = MLP(tuple(self.hidden), self.atoms, self.out_init_scale, self.layer_norm)(x)
        return out[..., 0] if self.atoms == 1 else out
