"""GSP predictor: buffer plumbing, reward, and learning a known mapping in both modes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.learners import GSPConfig, gsp_reward, make_gsp

NUM_ROBOTS = 4
W = jnp.array([0.8, -0.5, 0.3, 0.6])


def _data(key, num):
    """label = tanh(1.5 * w . x); 20 % of robots failed (input 0)."""
    key_x, key_fail = jax.random.split(key)
    x = jax.random.uniform(key_x, (num, NUM_ROBOTS), minval=-1.0, maxval=1.0)
    x = jnp.where(jax.random.uniform(key_fail, x.shape) < 0.2, 0.0, x)
    return x, jnp.tanh(1.5 * x @ W)


def _small(mode, **kw):
    fields = dict(mode=mode, hidden=(64, 64), actor_lr=1e-3, buffer_size=4096, batch_size=100)
    return GSPConfig(**{**fields, **kw})


def test_defaults_and_validation():
    c = GSPConfig()
    assert (c.mode, c.hidden, c.actor_lr, c.critic_lr) == ("ddpg", (400, 300), 1e-4, 1e-3)
    assert (c.lr, c.buffer_size, c.batch_size, c.noise_std, c.discount) == (
        1e-3, 100_000, 100, 0.1, 0.0
    )  # fmt: skip
    for field, value in [("mode", "pg"), ("discount", 0.9), ("noise_std", -1.0), ("lr", 0.0)]:
        with pytest.raises(ValueError, match=field):
            GSPConfig(**{field: value})


def test_reward_by_hand():
    # -1 + cos(0) = 0 ; -1 + cos(pi/2 * 1) = -1 with scale pi/2 ; -1 + cos(2) = -1.4161
    np.testing.assert_allclose(gsp_reward(jnp.array(0.3), jnp.array(0.3)), 0.0, atol=1e-7)
    np.testing.assert_allclose(gsp_reward(1.0, 0.0, np.pi / 2), -1.0, atol=1e-6)
    np.testing.assert_allclose(gsp_reward(1.0, -1.0), -1.0 + np.cos(2.0), rtol=1e-6)


@pytest.mark.parametrize("mode", ["mse", "ddpg"])
def test_init_predict_add_shapes(mode):
    gsp = make_gsp(_small(mode, buffer_size=8), NUM_ROBOTS)
    state = gsp.init(jax.random.key(0))
    assert ("critic" in state.params) == (mode == "ddpg")
    x, y = _data(jax.random.key(1), 5)
    pred = jax.jit(gsp.predict)(state, x)
    assert pred.shape == (5,) and pred.dtype == jnp.float32
    assert np.all(np.abs(np.asarray(pred)) <= 1.0)
    state = jax.jit(gsp.add)(state, x, y, jnp.array([True, False, True, True, False]))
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
        state = gsp.add(state, x, y, jnp.ones(4096, bool))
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
