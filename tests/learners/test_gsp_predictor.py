"""GSP predictor: buffer plumbing, reward, and learning a known mapping in both modes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.learners import (
    GSPConfig,
    GSPSample,
    Transition,
    gsp_reward,
    make_ddpg,
    make_gsp,
)
from jaxswarm.learners.gsp import paper_ddpg_config

NUM_ROBOTS = 4
W = jnp.array([0.8, -0.5, 0.3, 0.6])


def _data(key, num):
    """label = tanh(1.5 * w . x); 20 % of robots failed (input 0)."""
    key_x, key_fail = jax.random.split(key)
    x = jax.random.uniform(key_x, (num, NUM_ROBOTS), minval=-1.0, maxval=1.0)
    x = jnp.where(jax.random.uniform(key_fail, x.shape) < 0.2, 0.0, x)
    return x, jnp.tanh(1.5 * x @ W)


def _samples(x, y, prediction=None, next_x=None, terminated=None):
    """GSPSample batch; by default the prediction 0, the next broadcasts x, not terminated."""
    n = x.shape[0]
    return GSPSample(
        inputs=x,
        label=y,
        prediction=jnp.zeros(n) if prediction is None else prediction,
        next_inputs=x if next_x is None else next_x,
        terminated=jnp.zeros(n, bool) if terminated is None else terminated,
    )


def _small(mode, **kw):
    fields = dict(mode=mode, hidden=(64, 64), actor_lr=1e-3, buffer_size=4096, batch_size=100)
    return GSPConfig(**{**fields, **kw})


def test_defaults_and_validation():
    c = GSPConfig()
    assert (c.mode, c.hidden, c.actor_lr, c.critic_lr) == ("ddpg_paper", (400, 300), 1e-4, 1e-3)
    assert (c.lr, c.buffer_size, c.batch_size, c.noise_std, c.discount) == (
        1e-3, 100_000, 100, 0.1, None
    )  # fmt: skip
    assert (c.discount, c.effective_discount) == (None, 0.99)
    assert (
        GSPConfig(mode="ddpg").effective_discount == GSPConfig(mode="mse").effective_discount == 0
    )
    for field, value in [("mode", "pg"), ("noise_std", -1.0), ("lr", 0.0)]:
        with pytest.raises(ValueError, match=field):
            GSPConfig(**{field: value})
    with pytest.raises(ValueError, match="discount"):
        GSPConfig(mode="ddpg", discount=0.9)  # a bandit has no return to discount
    # the paper's form: Lillicrap's discount unless set, any discount in [0, 1)
    paper = GSPConfig(mode="ddpg_paper")
    assert (paper.effective_discount, paper.tau, paper.critic_weight_decay) == (0.99, 1e-3, 1e-2)
    assert (paper.ou_theta, paper.ou_sigma) == (0.15, 0.2)
    assert GSPConfig(mode="ddpg_paper", discount=0.0).effective_discount == 0.0
    with pytest.raises(ValueError, match="discount"):
        GSPConfig(mode="ddpg_paper", discount=1.0)


def test_reward_by_hand():
    # -1 + cos(0) = 0 ; -1 + cos(pi/2 * 1) = -1 with scale pi/2 ; -1 + cos(2) = -1.4161
    np.testing.assert_allclose(gsp_reward(jnp.array(0.3), jnp.array(0.3)), 0.0, atol=1e-7)
    np.testing.assert_allclose(gsp_reward(1.0, 0.0, np.pi / 2), -1.0, atol=1e-6)
    np.testing.assert_allclose(gsp_reward(1.0, -1.0), -1.0 + np.cos(2.0), rtol=1e-6)


@pytest.mark.parametrize("mode", ["mse", "ddpg", "ddpg_paper"])
def test_init_predict_add_shapes(mode):
    gsp = make_gsp(_small(mode, buffer_size=8), NUM_ROBOTS)
    state = gsp.init(jax.random.key(0))
    assert ("critic" in state.params) == mode.startswith("ddpg")
    x, y = _data(jax.random.key(1), 5)
    pred = jax.jit(gsp.predict)(state, x)
    assert pred.shape == (5,) and pred.dtype == jnp.float32
    assert np.all(np.abs(np.asarray(pred)) <= 1.0)
    state = jax.jit(gsp.add)(state, _samples(x, y), jnp.array([True, False, True, True, False]))
    assert int(state.buffer.size) == 3
    np.testing.assert_array_equal(state.buffer.data.label[:3], y[jnp.array([0, 2, 3])])
    state, metrics = jax.jit(gsp.update)(jax.random.key(2), state)
    assert int(state.step) == 1
    assert all(np.isfinite(float(v)) for v in metrics.values())


def _train_and_eval(mode, num_updates):
    gsp = make_gsp(_small(mode), NUM_ROBOTS)

    @jax.jit
    def run(key):
        key_init, key_data, key_updates = jax.random.split(key, 3)
        state = gsp.init(key_init)
        x, y = _data(key_data, 4096)
        state = gsp.add(state, _samples(x, y), jnp.ones(4096, bool))
        state, _ = jax.lax.scan(
            lambda s, k: gsp.update(k, s), state, jax.random.split(key_updates, num_updates)
        )
        x_test, y_test = _data(jax.random.key(123), 2000)
        return jnp.mean(jnp.square(gsp.predict(state, x_test) - y_test)), jnp.mean(y_test**2)

    return run(jax.random.key(0))


def test_mse_mode_learns_mapping():
    mse, baseline = _train_and_eval("mse", 500)
    assert float(mse) < 0.01, (float(mse), float(baseline))


def test_ddpg_mode_clearly_beats_predicting_zero():
    mse, baseline = _train_and_eval("ddpg", 500)
    # baseline is the error of predicting 0 (~0.36); ask for 5x better
    assert float(mse) < 0.2 * float(baseline), (float(mse), float(baseline))


def test_one_step_modes_act_with_the_deterministic_prediction():
    for mode in ("ddpg", "mse"):
        gsp = make_gsp(_small(mode), NUM_ROBOTS)
        state = gsp.init(jax.random.key(0), 5)
        x, _ = _data(jax.random.key(1), 5)
        prediction, same = gsp.act(jax.random.key(2), state, x)
        np.testing.assert_array_equal(prediction, gsp.predict(state, x))
        assert same is state


def test_paper_form_explores_with_ou_noise_when_acting():
    gsp = make_gsp(_small("ddpg_paper"), NUM_ROBOTS)
    state = gsp.init(jax.random.key(0), 5)
    assert state.noise.shape == (5, 1)
    x, _ = _data(jax.random.key(1), 5)
    explored, state = jax.jit(gsp.act)(jax.random.key(2), state, x)
    deterministic = gsp.predict(state, x)
    assert not np.allclose(explored, deterministic)  # the robots see the explored prediction
    np.testing.assert_allclose(explored, np.clip(deterministic + state.noise[:, 0], -1, 1))
    reset = gsp.reset_exploration(state, jnp.array([True, False, False, False, True]))
    np.testing.assert_array_equal(reset.noise[jnp.array([0, 4])], 0.0)
    np.testing.assert_array_equal(reset.noise[1:4], state.noise[1:4])


def test_paper_form_is_ddpg_on_prediction_transitions():
    # One update of the paper's GSP must be one update of the policy's own DDPG learner on
    # (P_t, prediction, -1 + cos(label - prediction), P_t+1, terminated).
    config = _small("ddpg_paper", discount=0.9, batch_size=64, buffer_size=64)
    gsp = make_gsp(config, NUM_ROBOTS)
    state = gsp.init(jax.random.key(0), 1)
    keys = jax.random.split(jax.random.key(1), 4)
    x, y = _data(keys[0], 64)
    next_x, _ = _data(keys[1], 64)
    prediction = jax.random.uniform(keys[2], (64,), minval=-1.0, maxval=1.0)
    terminated = jax.random.bernoulli(keys[3], 0.3, (64,))
    state = gsp.add(state, _samples(x, y, prediction, next_x, terminated), jnp.ones(64, bool))
    key = jax.random.key(2)
    updated, metrics = jax.jit(gsp.update)(key, state)

    # the same batch as the update draws (its first key half samples the buffer)
    index = jax.random.randint(jax.random.split(key)[0], (64,), 0, 64)
    ddpg = make_ddpg(paper_ddpg_config(config), NUM_ROBOTS, action_dim=1, action_bound=1.0)
    learner = ddpg.init(jax.random.key(0), jnp.zeros(NUM_ROBOTS), 1)
    batch = Transition(
        obs=x[index],
        action=prediction[index, None],
        reward=gsp_reward(y[index], prediction[index]),
        next_obs=next_x[index],
        terminated=terminated[index],
        num_steps=jnp.ones(64, jnp.int32),
    )
    expected, expected_metrics = jax.jit(ddpg.update)(jax.random.split(key)[1], learner, batch)
    np.testing.assert_allclose(metrics["critic_loss"], expected_metrics["critic_loss"], rtol=1e-6)
    for got, want in zip(
        jax.tree.leaves((updated.params, updated.target_params)),
        jax.tree.leaves((expected.params, expected.target_params)),
        strict=True,
    ):
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-7)
    assert float(jnp.mean(batch.reward)) < -0.05  # rewards are the GSP's, not zero


def test_paper_form_learns_the_mapping_too():
    # More slowly than the bandit at the same 500 updates (tau 1e-3, weight decay, a noisier
    # bootstrapped target): about a third of predicting zero's error where the bandit is below
    # a fifth. benchmarks/README.md compares the two in training.
    mse, baseline = _train_and_eval("ddpg_paper", 500)
    assert float(mse) < 0.5 * float(baseline), (float(mse), float(baseline))
