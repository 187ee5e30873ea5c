"""DDPG/TD3: config, exploration, delayed updates and continuous probe environments."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.learners import Actor, Critic, DDPGConfig, Transition, make_ddpg, td3_config
from jaxswarm.learners.ddpg import make_optimizers, smoothed_target_action

from .fitting import fit

BOUND = 0.1
SMALL_FIELDS = dict(
    hidden=(32, 32), actor_lr=1e-3, critic_lr=1e-3, tau=0.05, critic_weight_decay=0.0
)
SMALL = DDPGConfig(**SMALL_FIELDS)
CONFIGS = {"ddpg": SMALL, "td3": td3_config(**SMALL_FIELDS)}
# TD3 with a distributional critic whose support covers the probes' returns.
DISTRIBUTIONAL = td3_config(**SMALL_FIELDS, critic_atoms=31, critic_v_min=-1.0, critic_v_max=2.0)
PROBED = {**CONFIGS, "td3-distributional": DISTRIBUTIONAL}


def _first_critic_q(config, state, obs, action):
    """Q of the first critic: its output, or a distributional critic's expected return."""
    critic = Critic(hidden=config.hidden, atoms=config.critic_atoms)
    out = critic.apply(jax.tree.map(lambda x: x[0], state.params["critic"]), obs, action)
    if config.critic_atoms == 1:
        return out
    support = jnp.linspace(config.critic_v_min, config.critic_v_max, config.critic_atoms)
    return jax.nn.softmax(out, axis=-1) @ support


def _one_step_batch(key, reward_fn, num=256, obs_dim=3):
    key_obs, key_act = jax.random.split(key)
    obs = jax.random.normal(key_obs, (num, obs_dim))
    action = jax.random.uniform(key_act, (num, 2), minval=-BOUND, maxval=BOUND)
    return Transition(
        obs=obs,
        action=action,
        reward=reward_fn(obs, action),
        next_obs=obs,
        terminated=jnp.ones(num, bool),
        num_steps=jnp.ones(num, jnp.int32),
    )


def test_defaults_are_lillicrap_and_td3_switches():
    c = DDPGConfig()
    assert (c.gamma, c.actor_lr, c.critic_lr, c.tau) == (0.99, 1e-4, 1e-3, 1e-3)
    assert (c.critic_weight_decay, c.hidden, c.exploration) == (1e-2, (400, 300), "ou")
    assert (c.ou_theta, c.ou_sigma, c.batch_size, c.buffer_size) == (0.15, 0.2, 100, 1_000_000)
    assert (c.twin_critics, c.policy_delay, c.target_smoothing) == (False, 1, False)
    t = td3_config(actor_lr=3e-4)
    assert (t.twin_critics, t.policy_delay, t.target_smoothing) == (True, 2, True)
    assert (t.target_noise, t.target_noise_clip, t.actor_lr) == (0.2, 0.5, 3e-4)


@pytest.mark.parametrize(
    "field, value",
    [("tau", 0.0), ("tau", 2.0), ("exploration", "eps"), ("policy_delay", 0),
     ("loss", "l3"), ("ou_sigma", -0.1), ("critic_weight_decay", -1.0), ("gamma", 0.0),
     ("critic_atoms", 0), ("critic_v_min", 30.0), ("actor_preactivation_penalty", -1.0),
     ("actor_preactivation_margin", -1.0)],
)  # fmt: skip
def test_config_validation_names_field(field, value):
    with pytest.raises(ValueError, match=field):
        DDPGConfig(**{field: value})


@pytest.mark.parametrize("exploration", ["ou", "gaussian"])
def test_act_explores_within_bound_and_resets_noise(exploration):
    config = dataclasses.replace(SMALL, exploration=exploration, ou_sigma=3.0, gaussian_std=3.0)
    learner = make_ddpg(config, obs_dim=3, action_dim=2, action_bound=BOUND)
    state = jax.jit(learner.init, static_argnums=2)(jax.random.key(0), jnp.zeros(3), 4)
    assert state.noise.shape == (4, 2)
    act = jax.jit(learner.act, static_argnums=3)
    obs = jax.random.normal(jax.random.key(1), (4, 3))
    a, state2 = act(jax.random.key(2), state, obs, True)
    assert a.shape == (4, 2) and a.dtype == jnp.float32
    assert np.all(np.abs(np.asarray(a)) <= BOUND + 1e-7)
    assert np.any(np.abs(np.asarray(a)) > 0.5 * BOUND)  # big noise reaches the clip
    greedy, same = act(jax.random.key(2), state, obs, False)
    np.testing.assert_array_equal(greedy, learner.policy(state, obs))
    np.testing.assert_array_equal(same.noise, state.noise)  # greedy acting leaves noise alone
    if exploration == "ou":
        assert not np.allclose(state2.noise, 0.0)
        reset = learner.reset_exploration(state2, jnp.array([True, False, True, False]))
        np.testing.assert_array_equal(reset.noise[0], 0.0)
        np.testing.assert_array_equal(reset.noise[1], state2.noise[1])
    else:
        np.testing.assert_array_equal(state2.noise, 0.0)  # Gaussian noise is memoryless


def test_policy_delay_and_twin_critics():
    config = CONFIGS["td3"]
    assert config.twin_critics and config.policy_delay == 2
    learner = make_ddpg(config, obs_dim=3)
    state = jax.jit(learner.init, static_argnums=2)(jax.random.key(0), jnp.zeros(3), 1)
    # two critics with a leading axis, initialised differently
    kernel = state.params["critic"]["params"]["MLP_0"]["Dense_0"]["kernel"]
    assert kernel.shape[0] == 2 and not np.allclose(kernel[0], kernel[1])
    batch = _one_step_batch(jax.random.key(1), lambda o, a: a[:, 0])
    update = jax.jit(learner.update)
    s1, m1 = update(jax.random.key(2), state, batch)
    # step 1: critic moved, actor and targets did not
    assert not bool(m1["actor_updated"])
    jax.tree.map(np.testing.assert_array_equal, s1.params["actor"], state.params["actor"])
    jax.tree.map(np.testing.assert_array_equal, s1.target_params, state.target_params)
    assert not np.allclose(s1.params["critic"]["params"]["MLP_0"]["Dense_0"]["kernel"], kernel)
    s2, m2 = update(jax.random.key(3), s1, batch)
    assert bool(m2["actor_updated"])
    leaf = lambda p: p["actor"]["params"]["MLP_0"]["Dense_0"]["kernel"]
    assert not np.allclose(leaf(s2.params), leaf(s1.params))
    assert not np.allclose(leaf(s2.target_params), leaf(s1.target_params))
    # the Adam state of the actor only advanced once
    assert int(s2.opt_state["actor"][0].count) == 1
    assert int(s2.opt_state["critic"][0].count) == 2


def _pinned_at_the_bound(state):
    """The state with its actor's output bias at 30: tanh(u) is 1 to float precision."""
    params = jax.tree.map(lambda x: x, state.params)
    last = max(k for k in params["actor"]["params"]["MLP_0"] if k.startswith("Dense_"))
    bias = params["actor"]["params"]["MLP_0"][last]["bias"]
    params["actor"]["params"]["MLP_0"][last]["bias"] = bias + 30.0
    return state.replace(params=params)


@pytest.mark.parametrize("penalty, margin", [(0.0, 0.0), (1e-3, 0.0), (1e-3, 3.0)])
def test_preactivation_penalty_brings_a_saturated_actor_back(penalty, margin):
    """Once tanh rounds to the bound its gradient is exactly zero, so the actor stays pinned
    whatever the critic learns; the penalty on the pre-activation gives Adam a gradient that
    pulls it inside, where the critic's takes it on towards the better action. With a margin
    it pulls only to the margin, which is enough for the critic's gradient to take over."""
    config = dataclasses.replace(
        SMALL, actor_preactivation_penalty=penalty, actor_preactivation_margin=margin
    )
    learner = make_ddpg(config, obs_dim=3, action_bound=BOUND)
    state = jax.jit(learner.init, static_argnums=2)(jax.random.key(0), jnp.zeros(3), 1)
    state = _pinned_at_the_bound(state)
    # the best action is the lower bound, the opposite of where the actor is pinned
    batch = _one_step_batch(jax.random.key(1), lambda o, a: -jnp.sum(a, axis=-1) / BOUND)
    update = jax.jit(learner.update)
    for i in range(200):
        state, _ = update(jax.random.key(2 + i), state, batch)
    action = np.asarray(learner.policy(state, batch.obs)) / BOUND
    if penalty:
        assert np.mean(action == 1.0) < 0.1 and np.mean(action) < 0.0
    else:
        np.testing.assert_array_equal(action, 1.0)


def test_a_margin_without_a_penalty_is_refused():
    with pytest.raises(
        ValueError, match="actor_preactivation_margin=3.0 .*actor_preactivation_penalty > 0"
    ):
        DDPGConfig(actor_preactivation_margin=3.0)


def test_a_margin_leaves_an_actor_inside_it_untouched():
    """A fresh actor's pre-activations are small: with a margin the penalty adds nothing, so
    the update equals the one without a penalty bit for bit; without a margin it does not."""
    learner = make_ddpg(SMALL, obs_dim=3, action_bound=BOUND)
    state = jax.jit(learner.init, static_argnums=2)(jax.random.key(0), jnp.zeros(3), 1)
    batch = _one_step_batch(jax.random.key(1), lambda o, a: -jnp.sum(a, axis=-1))

    def actor_after(**fields):
        updated = make_ddpg(dataclasses.replace(SMALL, **fields), obs_dim=3, action_bound=BOUND)
        new, _ = jax.jit(updated.update)(jax.random.key(2), state, batch)
        return jax.tree.leaves(new.params["actor"])

    plain = actor_after()
    inside = actor_after(actor_preactivation_penalty=1.0, actor_preactivation_margin=3.0)
    for a, b in zip(plain, inside, strict=True):
        np.testing.assert_array_equal(a, b)
    pulled = actor_after(actor_preactivation_penalty=1.0)
    assert any(not np.array_equal(a, b) for a, b in zip(plain, pulled, strict=True))


@pytest.mark.parametrize("algo", ["ddpg", "td3"])
def test_both_learning_rates_finish_their_anneal_together(algo):
    # TD3's actor steps once per two iterations; over the run both rates must reach a tenth.
    iterations = 10
    config = dataclasses.replace(CONFIGS[algo], lr_anneal_steps=iterations, actor_lr=1e-3)
    actor_opt, critic_opt = make_optimizers(config)
    params = jnp.zeros(3)
    ones = jnp.ones(3)  # a constant gradient: Adam's direction is 1, so a step is the rate

    def last_step(opt, steps):
        state = opt.init(params)
        for _ in range(steps):
            update, state = opt.update(ones, state, params)
        return -float(update[0])

    actor_steps = iterations // config.policy_delay
    np.testing.assert_allclose(last_step(actor_opt, actor_steps + 1), 0.1e-3, rtol=1e-3)
    np.testing.assert_allclose(
        last_step(critic_opt, iterations + 1), 0.1 * config.critic_lr, rtol=1e-3
    )


@pytest.mark.parametrize("algo", list(PROBED))
def test_probe_reward_equals_action_saturates_at_bound(algo):
    # r = action[0]: the best action has action[0] = +bound
    batch = _one_step_batch(jax.random.key(0), lambda o, a: a[:, 0])
    learner = make_ddpg(PROBED[algo], obs_dim=3, action_dim=2, action_bound=BOUND)
    state, _ = fit(learner, batch, 700)
    a = learner.policy(state, batch.obs)
    assert np.all(np.asarray(a[:, 0]) > 0.9 * BOUND), np.asarray(a[:, 0]).min()


@pytest.mark.parametrize("algo", list(PROBED))
def test_probe_two_step_chain_gives_gamma(algo):
    # s0 -(r=0)-> s1 -(r=1, terminated)->; Q(s1, a) = 1, Q(s0, a) = gamma.
    # The s1 half is the one-step constant-reward probe (Q = r).
    config = dataclasses.replace(PROBED[algo], gamma=0.5)
    s0, s1 = jnp.array([1.0, 0.0]), jnp.array([0.0, 1.0])
    num = 64
    action = jax.random.uniform(jax.random.key(0), (2 * num, 2), minval=-BOUND, maxval=BOUND)
    batch = Transition(
        obs=jnp.concatenate([jnp.tile(s0, (num, 1)), jnp.tile(s1, (num, 1))]),
        action=action,
        reward=jnp.concatenate([jnp.zeros(num), jnp.ones(num)]),
        next_obs=jnp.tile(s1, (2 * num, 1)),
        terminated=jnp.concatenate([jnp.zeros(num, bool), jnp.ones(num, bool)]),
        num_steps=jnp.ones(2 * num, jnp.int32),
    )
    state, _ = fit(make_ddpg(config, obs_dim=2), batch, 800)
    q = _first_critic_q(config, state, batch.obs, action)
    np.testing.assert_allclose(q[num:], 1.0, atol=0.05)
    np.testing.assert_allclose(q[:num], 0.5, atol=0.05)


# Targets whose parts are visible in the loss: a unit action bound (so that the target action
# moves the critics' output) and zero rewards (so that the bootstrapped term is all of it).
WIDE = 1.0


def _critic_batch(key, num=128, obs_dim=3):
    keys = jax.random.split(key, 3)
    return Transition(
        obs=jax.random.normal(keys[0], (num, obs_dim)),
        action=jax.random.uniform(keys[1], (num, 2), minval=-WIDE, maxval=WIDE),
        reward=jnp.zeros(num),
        next_obs=jax.random.normal(keys[2], (num, obs_dim)),
        terminated=jnp.zeros(num, bool),
        num_steps=jnp.ones(num, jnp.int32),
    )


def _expected_critic_loss(config, state, batch, reduce, target_action=None):
    return float(
        jax.jit(_critic_loss_by_hand, static_argnums=(0, 3, 4))(
            config, state, batch, reduce, target_action
        )
    )


def _critic_loss_by_hand(config, state, batch, reduce, target_action=None):
    """The critic loss computed from the networks by hand: sum over critics of the mean squared
    TD error against ``r + gamma * reduce(target critics at the target action)``."""
    actor, critic = Actor(2, WIDE, config.hidden), Critic(hidden=config.hidden)
    a_t = actor.apply(state.target_params["actor"], batch.next_obs)
    a_t = a_t if target_action is None else target_action(a_t)
    twin = lambda p, o, a: jax.vmap(critic.apply, in_axes=(0, None, None))(p, o, a)
    q_next = reduce(twin(state.target_params["critic"], batch.next_obs, a_t), axis=0)
    q = twin(state.params["critic"], batch.obs, batch.action)
    target = batch.reward + config.gamma * q_next
    return jnp.sum(jnp.mean(jnp.square(target - q), axis=-1))


def test_td3_target_takes_the_minimum_of_its_twin_critics():
    config = dataclasses.replace(CONFIGS["td3"], target_smoothing=False)
    learner = make_ddpg(config, obs_dim=3, action_bound=WIDE)
    state = learner.init(jax.random.key(0), jnp.zeros(3), 1)
    batch = _critic_batch(jax.random.key(1))
    _, metrics = jax.jit(learner.update)(jax.random.key(2), state, batch)
    with_min = _expected_critic_loss(config, state, batch, jnp.min)
    with_max = _expected_critic_loss(config, state, batch, jnp.max)
    assert abs(with_min - with_max) > 0.05 * with_min  # the twins disagree at init
    np.testing.assert_allclose(float(metrics["critic_loss"]), with_min, rtol=1e-5)


def test_td3_smooths_the_target_action_with_clipped_noise():
    config = CONFIGS["td3"]
    assert config.target_smoothing
    learner = make_ddpg(config, obs_dim=3, action_bound=WIDE)
    state = learner.init(jax.random.key(0), jnp.zeros(3), 1)
    batch = _critic_batch(jax.random.key(1))
    key = jax.random.key(2)
    _, metrics = jax.jit(learner.update)(key, state, batch)
    smooth = lambda a: smoothed_target_action(
        key, a, WIDE, config.target_noise, config.target_noise_clip
    )
    smoothed = _expected_critic_loss(config, state, batch, jnp.min, smooth)
    unsmoothed = _expected_critic_loss(config, state, batch, jnp.min)
    assert abs(smoothed - unsmoothed) > 0.01 * unsmoothed
    np.testing.assert_allclose(float(metrics["critic_loss"]), smoothed, rtol=1e-5)


def test_smoothing_noise_has_the_configured_scale_clip_and_bound():
    # noise 0.2 and clip 0.5 of the bound: std 0.02 before the clip at +-0.05
    action = jnp.zeros((20_000, 2))
    smoothed = np.asarray(smoothed_target_action(jax.random.key(0), action, BOUND, 0.2, 0.5))
    assert np.abs(smoothed).max() <= 0.05 + 1e-7 and np.abs(smoothed).max() > 0.045
    np.testing.assert_allclose(smoothed.std(), 0.02, rtol=0.05)  # 2.5 sigma: barely clipped
    # a wide noise is clipped at +-0.05, and the result stays within the action bound
    at_bound = np.asarray(smoothed_target_action(jax.random.key(1), action + BOUND, BOUND, 5, 0.5))
    assert np.all(at_bound <= BOUND) and np.all(at_bound >= BOUND - 0.05 - 1e-7)
    assert np.mean(at_bound == BOUND) > 0.4  # half the draws push past the bound
