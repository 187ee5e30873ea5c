"""jit / vmap / determinism properties shared by every learner and the GSP predictor."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jaxswarm.learners import (
    DDPGConfig,
    DQNConfig,
    GSPConfig,
    LearnerState,
    make_ddpg,
    make_dqn,
    make_gsp,
    make_transition,
    td3_config,
)

OBS_DIM, NUM_ACTORS, BATCH = 5, 3, 16


def _learner(name):
    if name == "dqn":
        return make_dqn(DQNConfig(hidden=(16, 16)), OBS_DIM), None
    if name == "ddqn":
        return make_dqn(DQNConfig(hidden=(16, 16), double=True), OBS_DIM), None
    if name == "ddpg":
        return make_ddpg(DDPGConfig(hidden=(16, 16)), OBS_DIM), 2
    return make_ddpg(td3_config(hidden=(16, 16)), OBS_DIM), 2


def _batch(key, action_dim):
    b = make_transition(OBS_DIM, action_dim, (BATCH,))
    k1, k2, k3, k4 = jax.random.split(key, 4)
    action = (
        jax.random.randint(k2, (BATCH,), 0, 9)
        if action_dim is None
        else jax.random.uniform(k2, (BATCH, action_dim), minval=-0.1, maxval=0.1)
    )
    return b.replace(
        obs=jax.random.normal(k1, (BATCH, OBS_DIM)),
        next_obs=jax.random.normal(k3, (BATCH, OBS_DIM)),
        reward=jax.random.normal(k4, (BATCH,)),
        action=action,
        terminated=jnp.arange(BATCH) % 4 == 0,
    )


ALGOS = ["dqn", "ddqn", "ddpg", "td3"]


@pytest.mark.parametrize("algo", ALGOS)
def test_same_key_bit_identical_different_keys_differ(algo):
    learner, action_dim = _learner(algo)
    obs0 = jnp.zeros(OBS_DIM)
    batch = _batch(jax.random.key(9), action_dim)

    def run(key):
        key_init, key_update = jax.random.split(key)
        state = learner.init(key_init, obs0, NUM_ACTORS)
        state, metrics = learner.update(key_update, state, batch)
        state, metrics = learner.update(key_update, state, batch)
        return state, metrics

    run = jax.jit(run)
    a = run(jax.random.key(0))
    b = run(jax.random.key(0))
    chex.assert_trees_all_equal(a, b)  # bit-identical
    c = run(jax.random.key(1))
    leaves_a, leaves_c = jax.tree.leaves(a[0].params), jax.tree.leaves(c[0].params)
    assert any(not np.array_equal(x, y) for x, y in zip(leaves_a, leaves_c, strict=True))


@pytest.mark.parametrize("algo", ALGOS)
def test_update_and_act_trace_once(algo):
    chex.clear_trace_counter()
    learner, action_dim = _learner(algo)
    state = learner.init(jax.random.key(0), jnp.zeros(OBS_DIM), NUM_ACTORS)
    update = jax.jit(chex.assert_max_traces(learner.update, n=1))
    act = jax.jit(chex.assert_max_traces(learner.act, n=1), static_argnums=3)
    obs = jnp.ones((NUM_ACTORS, OBS_DIM))
    for i in range(4):
        state, metrics = update(
            jax.random.key(i), state, _batch(jax.random.key(10 + i), action_dim)
        )
        _, state = act(jax.random.key(i), state, obs, True)
    assert int(state.step) == 4
    chex.assert_tree_all_finite((state, metrics))
    assert all(jnp.shape(v) == () for v in metrics.values())


@pytest.mark.parametrize("algo", ALGOS)
def test_vmap_over_seeds(algo):
    learner, action_dim = _learner(algo)
    batch = _batch(jax.random.key(3), action_dim)
    obs = jax.random.normal(jax.random.key(4), (NUM_ACTORS, OBS_DIM))

    def init_update_act(key):
        k1, k2, k3 = jax.random.split(key, 3)
        state = learner.init(k1, jnp.zeros(OBS_DIM), NUM_ACTORS)
        state, metrics = learner.update(k2, state, batch)
        action, state = learner.act(k3, state, obs, True)
        return state, metrics, action

    keys = jax.random.split(jax.random.key(0), 2)
    state, metrics, action = jax.jit(jax.vmap(init_update_act))(keys)
    single = jax.jit(init_update_act)(keys[1])
    assert isinstance(state, LearnerState)
    # every leaf gains a leading seed axis, dtypes unchanged; seed 1 matches the unbatched run
    jax.tree.map(
        lambda batched, one: (
            chex.assert_shape(batched, (2,) + one.shape),
            chex.assert_type(batched, one.dtype),
        ),
        (state, metrics, action),
        single,
    )
    chex.assert_trees_all_close(
        jax.tree.map(lambda x: x[1], (state, metrics, action)), single, atol=1e-5
    )
    if action_dim is None:
        assert action.shape == (2, NUM_ACTORS) and action.dtype == jnp.int32
    else:
        assert action.shape == (2, NUM_ACTORS, action_dim) and action.dtype == jnp.float32
    first = jax.tree.leaves(state.params)[-1]
    assert not np.array_equal(first[0], first[1])  # seeds differ


@pytest.mark.parametrize("mode", ["mse", "ddpg"])
def test_gsp_trace_once_vmap_and_determinism(mode):
    gsp = make_gsp(GSPConfig(mode=mode, hidden=(16,), buffer_size=64, batch_size=8), 4)
    x = jax.random.normal(jax.random.key(0), (10, 4))
    y = jnp.tanh(x.sum(-1))

    def run(key):
        k1, k2 = jax.random.split(key)
        state = gsp.init(k1)
        state = gsp.add(state, x, y, jnp.ones(10, bool))
        return gsp.update(k2, state)

    chex.clear_trace_counter()
    update = jax.jit(chex.assert_max_traces(gsp.update, n=1))
    state = gsp.add(gsp.init(jax.random.key(1)), x, y, jnp.ones(10, bool))
    for i in range(3):
        state, _ = update(jax.random.key(i), state)
    chex.assert_trees_all_equal(jax.jit(run)(jax.random.key(5)), jax.jit(run)(jax.random.key(5)))
    (states, metrics) = jax.jit(jax.vmap(run))(jax.random.split(jax.random.key(0), 2))
    assert states.buffer.data.inputs.shape == (2, 64, 4)
    assert all(v.shape == (2,) for v in metrics.values())
    first = jax.tree.leaves(states.params)[-1]
    assert not np.array_equal(first[0], first[1])
