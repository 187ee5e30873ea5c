"""Network shapes, output ranges and default sizes."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxswarm.learners import MLP, Actor, Critic, QNetwork


def test_mlp_shapes_and_layers():
    mlp = MLP(hidden=(8, 4), out=3)
    params = mlp.init(jax.random.key(0), jnp.zeros(5))
    kernels = [p["kernel"].shape for p in params["params"].values()]
    assert kernels == [(5, 8), (8, 4), (4, 3)]
    assert mlp.apply(params, jnp.ones((7, 5))).shape == (7, 3)


def test_qnetwork_defaults_to_paper_widths():
    net = QNetwork(num_actions=9)
    params = net.init(jax.random.key(0), jnp.zeros(6))
    inner = params["params"]["MLP_0"]
    assert [inner[k]["kernel"].shape for k in sorted(inner)] == [(6, 64), (64, 128), (128, 9)]
    assert net.apply(params, jnp.zeros((4, 6))).shape == (4, 9)


def test_actor_bounded_and_critic_scalar():
    actor = Actor(action_dim=2, action_bound=0.1, hidden=(16,))
    params = actor.init(jax.random.key(0), jnp.zeros(3))
    # huge inputs saturate tanh; the output stays within the bound
    a = actor.apply(params, 1e4 * jax.random.normal(jax.random.key(1), (100, 3)))
    assert a.shape == (100, 2)
    assert np.all(np.abs(np.asarray(a)) <= 0.1 + 1e-7)
    critic = Critic(hidden=(16,))
    cparams = critic.init(jax.random.key(2), jnp.zeros(3), jnp.zeros(2))
    assert critic.apply(cparams, jnp.zeros((5, 3)), jnp.zeros((5, 2))).shape == (5,)
    # Lillicrap's small final-layer init keeps initial outputs near zero
    q = critic.apply(cparams, jax.random.normal(jax.random.key(3), (50, 3)), a[:50])
    assert np.max(np.abs(np.asarray(q))) < 0.1


def test_layer_norm_sits_between_each_hidden_layer_and_its_relu():
    import dataclasses

    from jaxswarm.learners import DDPGConfig, DQNConfig, make_ddpg, make_dqn

    obs = jax.random.normal(jax.random.key(0), (5, 3))
    plain = QNetwork(num_actions=9, hidden=(8, 8)).init(jax.random.key(1), obs)
    normed = QNetwork(num_actions=9, hidden=(8, 8), layer_norm=True).init(jax.random.key(1), obs)
    mlp = normed["params"]["MLP_0"]
    assert "LayerNorm_0" not in plain["params"]["MLP_0"]
    assert sorted(k for k in mlp if k.startswith("LayerNorm")) == ["LayerNorm_0", "LayerNorm_1"]
    assert mlp["LayerNorm_0"]["scale"].shape == (8,)
    # A normalised hidden layer forgets its input's scale: Q(10 x) = Q(x) when the first Dense
    # has no bias (zero at init).
    net = QNetwork(num_actions=9, hidden=(8, 8), layer_norm=True)
    np.testing.assert_allclose(
        net.apply(normed, 10 * obs), net.apply(normed, obs), rtol=1e-4, atol=1e-5
    )
    # the config fields reach the networks the learners build
    dqn = make_dqn(DQNConfig(hidden=(8,), layer_norm=True), obs_dim=3)
    assert "LayerNorm_0" in dqn.init(jax.random.key(0), jnp.zeros(3), 1).params["params"]["MLP_0"]
    config = dataclasses.replace(DDPGConfig(hidden=(8,)), critic_layer_norm=True)
    params = make_ddpg(config, obs_dim=3).init(jax.random.key(0), jnp.zeros(3), 1).params
    assert "LayerNorm_0" in params["critic"]["params"]["MLP_0"]
    assert "LayerNorm_0" not in params["actor"]["params"]["MLP_0"]


def test_dueling_q_is_value_plus_centred_advantage():
    from jaxswarm.learners import DQNConfig, make_dqn

    obs = jax.random.normal(jax.random.key(0), (5, 3))
    net = QNetwork(num_actions=9, hidden=(8, 8), dueling=True)
    params = net.init(jax.random.key(1), obs)
    heads = params["params"]
    assert heads["value"]["kernel"].shape == (8, 1)
    assert heads["advantage"]["kernel"].shape == (8, 9)
    q = net.apply(params, obs)
    assert q.shape == (5, 9)
    # the mean over actions is the value head's output
    features = jax.nn.relu(obs @ heads["Dense_0"]["kernel"] + heads["Dense_0"]["bias"])
    features = jax.nn.relu(features @ heads["Dense_1"]["kernel"] + heads["Dense_1"]["bias"])
    value = features @ heads["value"]["kernel"] + heads["value"]["bias"]
    np.testing.assert_allclose(q.mean(axis=-1), value[:, 0], rtol=1e-5, atol=1e-6)
    # advantages are centred: a constant added to them leaves Q alone, one added to V does not
    shifted = jax.tree_util.tree_map(lambda x: x, params)
    shifted["params"]["advantage"]["bias"] = heads["advantage"]["bias"] + 5.0
    np.testing.assert_allclose(net.apply(shifted, obs), q, rtol=1e-5, atol=1e-5)
    shifted["params"]["value"]["bias"] = heads["value"]["bias"] + 5.0
    np.testing.assert_allclose(net.apply(shifted, obs), q + 5.0, rtol=1e-5, atol=1e-5)
    # the config field reaches the network the learner builds, and is off by default
    built = make_dqn(DQNConfig(hidden=(8,), dueling=True), obs_dim=3)
    assert "advantage" in built.init(jax.random.key(0), jnp.zeros(3), 1).params["params"]
    plain = make_dqn(DQNConfig(hidden=(8,)), obs_dim=3)
    assert "advantage" not in plain.init(jax.random.key(0), jnp.zeros(3), 1).params["params"]
