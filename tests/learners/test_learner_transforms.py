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
    GSPSample,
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


# DDQN's update runs every op of DQN's plus the selector pass, TD3 every op of DDPG's plus
# twin critics and smoothing (same code, static flags), so these two cover all four.
ALGOS = ["ddqn", "td3"]


@pytest.mark.parametrize("algo", ALGOS)
def test_update_traces_once_and_is_deterministic(algo):
    chex.clear_trace_counter()
    learner, action_dim = _learner(algo)
    obs0 = jnp.zeros(OBS_DIM)
    init = jax.jit(learner.init, static_argnums=2)
    state0 = init(jax.random.key(0), obs0, NUM_ACTORS)
    # different keys -> different network inits; the same key -> the same init
    other = init(jax.random.key(1), obs0, NUM_ACTORS)
    assert all(
        not np.array_equal(x, y)
        for x, y in zip(jax.tree.leaves(state0.params), jax.tree.leaves(other.params), strict=True)
        if np.asarray(x).std() > 0  # zero-initialised biases are equal by design
    )
    chex.assert_trees_all_equal(state0, init(jax.random.key(0), obs0, NUM_ACTORS))

    update = jax.jit(chex.assert_max_traces(learner.update, n=1))
    act = jax.jit(chex.assert_max_traces(learner.act, n=1), static_argnums=3)
    obs = jnp.ones((NUM_ACTORS, OBS_DIM))

    def run(state):
        outs = []
        for i in range(3):
            batch = _batch(jax.random.key(10 + i), action_dim)
            state, metrics = update(jax.random.key(i), state, batch)
            _, state = act(jax.random.key(i), state, obs, True)
            outs.append(metrics)
        return state, outs

    state_a, metrics_a = run(state0)
    state_b, metrics_b = run(state0)  # no retrace; bit-identical results
    chex.assert_trees_all_equal((state_a, metrics_a), (state_b, metrics_b))
    assert int(state_a.step) == 3
    chex.assert_tree_all_finite((state_a, metrics_a))
    assert all(jnp.shape(v) == () for v in metrics_a[-1].values())
    assert not np.array_equal(state_a.noise, state0.noise) or action_dim is None


# DQN/DDQN have no control flow to batch; TD3 (vmapped lax.cond of the policy delay) stays fast.
@pytest.mark.parametrize("algo", [pytest.param("ddqn", marks=pytest.mark.slow), "td3"])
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
    batched = jax.jit(jax.vmap(init_update_act))(keys)
    single = jax.eval_shape(init_update_act, keys[0])  # abstract: shapes/dtypes, no compile
    assert isinstance(batched[0], LearnerState)
    # every leaf gains a leading seed axis, dtypes unchanged
    jax.tree.map(
        lambda b, one: (chex.assert_shape(b, (2,) + one.shape), chex.assert_type(b, one.dtype)),
        batched,
        single,
    )
    state, _, action = batched
    if action_dim is None:
        assert action.shape == (2, NUM_ACTORS) and action.dtype == jnp.int32
    else:
        assert action.shape == (2, NUM_ACTORS, action_dim) and action.dtype == jnp.float32
    last = jax.tree.leaves(state.params)[-1]
    assert not np.array_equal(last[0], last[1])  # seeds differ
    chex.assert_tree_all_finite(batched)


@pytest.mark.parametrize(
    "mode", [pytest.param("mse", marks=pytest.mark.slow), "ddpg", "ddpg_paper"]
)
def test_gsp_trace_once_vmap_and_determinism(mode):
    gsp = make_gsp(GSPConfig(mode=mode, hidden=(16,), buffer_size=64, batch_size=8), 4)
    x = jax.random.normal(jax.random.key(0), (10, 4))
    y = jnp.tanh(x.sum(-1))
    samples = GSPSample(x, y, 0.5 * y, jnp.roll(x, 1, axis=0), jnp.zeros(10, bool))

    def run(key):
        k1, k2 = jax.random.split(key)
        state = gsp.init(k1)
        state = gsp.add(state, samples, jnp.ones(10, bool))
        return gsp.update(k2, state)

    chex.clear_trace_counter()
    update = jax.jit(chex.assert_max_traces(gsp.update, n=1))
    fill = jax.jit(lambda key: gsp.add(gsp.init(key), samples, jnp.ones(10, bool)))
    state = fill(jax.random.key(1))
    first = update(jax.random.key(7), state)
    for i in range(3):
        state, _ = update(jax.random.key(i), state)
    chex.assert_trees_all_equal(
        first,
        update(jax.random.key(7), fill(jax.random.key(1))),
    )
    (states, metrics) = jax.jit(jax.vmap(run))(jax.random.split(jax.random.key(0), 2))
    assert states.buffer.data.inputs.shape == (2, 64, 4)
    assert all(v.shape == (2,) for v in metrics.values())
    first = jax.tree.leaves(states.params)[-1]
    assert not np.array_equal(first[0], first[1])
