"""DQN/DDQN: config validation, act, probe environments (rejax-style)."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm.learners import DQNConfig, QNetwork, Transition, dqn, losses, make_dqn

from .fitting import fit

SMALL = DQNConfig(hidden=(32, 32), lr=3e-3, target_update_every=20, gamma=0.5)


def _q(config: DQNConfig, state, obs):
    """Q values (B, 9) of the learner's online network."""
    return QNetwork(num_actions=9, hidden=config.hidden).apply(state.params, obs)


def _transitions(obs, action, reward, next_obs, terminated, num_steps=1):
    n = obs.shape[0]
    return Transition(
        obs=jnp.asarray(obs, jnp.float32),
        action=jnp.asarray(action, jnp.int32),
        reward=jnp.broadcast_to(jnp.asarray(reward, jnp.float32), (n,)),
        next_obs=jnp.asarray(next_obs, jnp.float32),
        terminated=jnp.broadcast_to(jnp.asarray(terminated, bool), (n,)),
        num_steps=jnp.broadcast_to(jnp.asarray(num_steps, jnp.int32), (n,)),
    )


def test_defaults_are_the_papers():
    c = DQNConfig()
    assert (c.gamma, c.lr, c.buffer_size, c.batch_size) == (0.99997, 1e-4, 1_000_000, 100)
    assert (c.epsilon_start, c.epsilon_end, c.epsilon_decay) == (1.0, 0.01, 1e-6)
    assert (c.target_update_every, c.hidden, c.double, c.loss) == (1000, (64, 128), False, "mse")


@pytest.mark.parametrize(
    "field, value",
    [("gamma", 0.0), ("gamma", 1.5), ("lr", -1.0), ("loss", "l3"), ("epsilon_end", 2.0),
     ("target_update_every", 0), ("hidden", (64, 0)), ("hidden", [64]), ("max_grad_norm", 0.0),
     ("hold_exponent", 1.0), ("max_hold", 0), ("munchausen_alpha", 1.5),
     ("munchausen_tau", 0.0), ("munchausen_floor", 0.0)],
)  # fmt: skip
def test_config_validation_names_field(field, value):
    with pytest.raises(ValueError, match=field):
        DQNConfig(**{field: value})


@pytest.mark.parametrize(
    "fields, message",
    [(dict(atoms=0), "atoms=0"), (dict(atoms=2), "at least 3 atoms"),
     (dict(atoms=11, v_min=1.0, v_max=1.0), "v_min < v_max"),
     (dict(atoms=11, munchausen_alpha=0.9), "needs atoms=1"),
     (dict(atoms=11, loss="huber"), "loss='huber' does not apply")],
)  # fmt: skip
def test_distributional_config_validation_names_field(fields, message):
    with pytest.raises(ValueError, match=message):
        DQNConfig(**fields)


def test_munchausen_refuses_double_dqn():
    with pytest.raises(ValueError, match="munchausen_alpha=0.9 needs double=False"):
        DQNConfig(munchausen_alpha=0.9, double=True)


def test_held_exploration_lives_in_the_state_and_ends_with_the_episode():
    plain = make_dqn(DQNConfig(hidden=(8,)), obs_dim=3).init(jax.random.key(0), jnp.zeros(3), 6)
    assert plain.noise.shape == (6, 0)
    learner = make_dqn(DQNConfig(hidden=(8,), hold_exponent=1.5, max_hold=20), obs_dim=3)
    state = learner.init(jax.random.key(0), jnp.zeros(3), 6)
    assert state.noise.shape == (6, 2)
    act = jax.jit(learner.act, static_argnums=3)
    obs = jax.random.normal(jax.random.key(1), (6, 3))
    first, state = act(jax.random.key(2), state, obs, True)  # epsilon 1 at step 0
    left = np.asarray(state.noise[:, 1])
    assert left.max() > 0
    second, state = act(jax.random.key(3), state, obs, True)
    holding = left > 0
    np.testing.assert_array_equal(np.asarray(second)[holding], np.asarray(first)[holding])
    ended = learner.reset_exploration(state, jnp.ones(6, bool))
    np.testing.assert_array_equal(ended.noise[:, 1], 0)


def test_act_shapes_dtypes_and_epsilon():
    learner = make_dqn(DQNConfig(hidden=(8,)), obs_dim=3)
    state = learner.init(jax.random.key(0), jnp.zeros(3), 5)
    act = jax.jit(learner.act, static_argnums=3)
    obs = jax.random.normal(jax.random.key(1), (5, 3))
    a, same = act(jax.random.key(2), state, obs, True)
    assert a.shape == (5,) and a.dtype == jnp.int32
    assert np.all((np.asarray(a) >= 0) & (np.asarray(a) < 9))
    greedy, _ = act(jax.random.key(2), state, obs, False)
    np.testing.assert_array_equal(greedy, learner.policy(state, obs))
    assert learner.reset_exploration(state, jnp.ones(5, bool)) is state
    # epsilon comes from the learning-iteration counter: 1 at step 0, 0 from step 2 on here
    sched = make_dqn(DQNConfig(hidden=(8,), epsilon_end=0.0, epsilon_decay=0.5), obs_dim=3)
    act_s = jax.jit(sched.act, static_argnums=3)
    state = sched.init(jax.random.key(0), jnp.zeros(3), 5)
    many = jax.random.normal(jax.random.key(4), (5, 3))
    late = state.replace(step=jnp.asarray(2, jnp.int32))
    for i in range(5):
        a_late, _ = act_s(jax.random.key(i), late, many, True)
        np.testing.assert_array_equal(a_late, sched.policy(late, many))
    draws = np.stack([act_s(jax.random.key(i), state, many, True)[0] for i in range(40)])
    assert len(np.unique(draws)) > 5  # epsilon 1: uniform over the 9 actions


def test_probe_one_step_constant_reward():
    # every (s, a) ends with reward 1: Q = 1 everywhere
    obs = jax.random.normal(jax.random.key(0), (36, 2))
    action = jnp.arange(36) % 9
    batch = _transitions(obs, action, 1.0, obs, True)
    config = SMALL
    state, metrics = fit(make_dqn(config, obs_dim=2), batch, 400)
    q_taken = _q(config, state, obs)[jnp.arange(36), action]
    np.testing.assert_allclose(q_taken, 1.0, atol=0.05)
    assert float(metrics["loss"][-1]) < 1e-3


def _two_step_chain(s0_terminates=False):
    """s0 --(r=0)--> s1 --(r=1, terminated)--> end, every action from each state: (s0, s1, the
    18 transitions). With `s0_terminates` the first step ends the episode instead."""
    s0, s1 = jnp.array([1.0, 0.0]), jnp.array([0.0, 1.0])
    obs = jnp.concatenate([jnp.tile(s0, (9, 1)), jnp.tile(s1, (9, 1))])
    reward = jnp.concatenate([jnp.zeros(9), jnp.ones(9)])
    ends = jnp.concatenate([jnp.full(9, s0_terminates), jnp.ones(9, bool)])
    return (
        s0,
        s1,
        _transitions(obs, jnp.tile(jnp.arange(9), 2), reward, jnp.tile(s1, (18, 1)), ends),
    )


@pytest.mark.parametrize("double, num_steps", [(False, 1), (True, 2)])
def test_probe_two_step_chain_gives_gamma(double, num_steps):
    # s0 --(r=0, not terminated)--> s1 --(r=1, terminated)--> end
    # Q(s1, .) = 1 and Q(s0, .) = gamma**num_steps * 1 (num_steps = n of an n-step transition)
    s0, s1, batch = _two_step_chain()
    batch = batch.replace(num_steps=jnp.full(18, num_steps, jnp.int32))
    config = DQNConfig(hidden=(32, 32), lr=3e-3, target_update_every=20, gamma=0.5, double=double)
    learner = make_dqn(config, obs_dim=2)
    state, _ = fit(learner, batch, 800)
    q = _q(config, state, jnp.stack([s0, s1]))
    np.testing.assert_allclose(q[1], 1.0, atol=0.05)
    np.testing.assert_allclose(q[0], 0.5**num_steps, atol=0.05)


@pytest.mark.parametrize("terminated, expected", [(True, 0.0), (False, 0.5)])
def test_truncation_bootstraps_but_termination_does_not(terminated, expected):
    # s0 -> s1 with reward 0, where s1 is worth 1 (its own rows end with reward 1). A terminated
    # s0 row is worth 0; a truncated one (terminated=False) bootstraps: gamma * 1 = 0.5.
    s0, _, batch = _two_step_chain(s0_terminates=terminated)
    learner = make_dqn(SMALL, obs_dim=2)
    state, _ = fit(learner, batch, 600)
    np.testing.assert_allclose(_q(SMALL, state, s0[None])[0], expected, atol=0.05)


def _update_with_disagreeing_nets(config: DQNConfig):
    """One update from a state whose target net is another init than its online net, on 64
    random transitions (obs dim 3, none terminal): (state before, (obs, action, reward,
    next_obs), metrics)."""
    learner = make_dqn(config, obs_dim=3)
    state = learner.init(jax.random.key(0), jnp.zeros(3), 1)
    state = state.replace(target_params=learner.init(jax.random.key(1), jnp.zeros(3), 1).params)
    keys = jax.random.split(jax.random.key(2), 4)
    obs, next_obs = (jax.random.normal(k, (64, 3)) for k in keys[:2])
    action = jax.random.randint(keys[2], (64,), 0, 9)
    reward = jax.random.normal(keys[3], (64,))
    batch = _transitions(obs, action, reward, next_obs, False)
    _, metrics = jax.jit(learner.update)(jax.random.key(3), state, batch)
    return state, (obs, action, reward, next_obs), metrics


@pytest.mark.parametrize("double", [False, True])
def test_double_dqn_evaluates_the_online_argmax_with_the_target_net(double):
    # Online and target networks that disagree: the online argmax at s' is often not the
    # target's, so the DQN target (max of the target net) and the DDQN target (the target net
    # at the online argmax) differ, and the update's loss tells which one it used.
    config = DQNConfig(hidden=(16,), gamma=0.9, double=double)
    state, (obs, action, reward, next_obs), metrics = _update_with_disagreeing_nets(config)

    q_next_online = _q(config, state, next_obs)
    q_next_target = QNetwork(num_actions=9, hidden=config.hidden).apply(
        state.target_params, next_obs
    )
    a_online = np.argmax(q_next_online, axis=-1)
    assert np.mean(a_online != np.argmax(q_next_target, axis=-1)) > 0.3
    q_taken = np.asarray(_q(config, state, obs))[np.arange(64), action]
    targets = {
        False: reward + 0.9 * np.max(q_next_target, axis=-1),
        True: reward + 0.9 * np.asarray(q_next_target)[np.arange(64), a_online],
    }
    losses = {k: np.mean(np.square(t - q_taken)) for k, t in targets.items()}
    assert abs(losses[True] - losses[False]) > 1e-2 * losses[False]
    np.testing.assert_allclose(float(metrics["loss"]), losses[double], rtol=1e-5)


def test_munchausen_dqn_takes_its_policy_from_the_target_net():
    # Online and target networks that disagree: the log-policy bonus must come from the target
    # net at s_tm1 (as the soft value from it at s_t); the update's loss tells which it used.
    config = DQNConfig(hidden=(16,), gamma=0.9, munchausen_alpha=0.9, munchausen_tau=0.5)
    state, (obs, action, reward, next_obs), metrics = _update_with_disagreeing_nets(config)

    net = QNetwork(num_actions=9, hidden=config.hidden)
    q_target = {"obs": net.apply(state.target_params, obs)}
    q_target["next"] = net.apply(state.target_params, next_obs)
    q_online_obs = _q(config, state, obs)

    def loss_with(q_policy_obs):
        td = losses.munchausen_q_learning_td_error(
            q_online_obs, action, reward, jnp.full(64, 0.9), q_target["next"], q_policy_obs,
            tau=0.5, alpha=0.9, log_pi_floor=-1.0,
        )  # fmt: skip
        return float(np.mean(np.square(td)))

    right, wrong = loss_with(q_target["obs"]), loss_with(q_online_obs)
    assert abs(right - wrong) > 1e-2 * right
    np.testing.assert_allclose(float(metrics["loss"]), right, rtol=1e-5)


@pytest.mark.parametrize("munchausen_alpha", [None, 0.9])
def test_probe_action_dependent_reward_gives_right_argmax(munchausen_alpha):
    # one step; the rewarded action depends on the sign of obs[0]: 2 if positive else 6
    obs = jax.random.normal(jax.random.key(0), (32, 2))
    obs_rep = jnp.repeat(obs, 9, axis=0)  # every action for every obs
    action = jnp.tile(jnp.arange(9), 32)
    best = jnp.where(obs_rep[:, 0] > 0, 2, 6)
    reward = (action == best).astype(jnp.float32)
    batch = _transitions(obs_rep, action, reward, obs_rep, True)
    learner = make_dqn(dataclasses.replace(SMALL, munchausen_alpha=munchausen_alpha), obs_dim=2)
    state, _ = fit(learner, batch, 500)
    test_obs = jnp.array([[1.0, 0.3], [2.0, -1.0], [-1.0, 0.5], [-0.7, -0.2]])
    np.testing.assert_array_equal(learner.policy(state, test_obs), [2, 2, 6, 6])


def test_target_network_is_a_hard_copy_every_k_updates():
    obs = jax.random.normal(jax.random.key(0), (9, 2))
    batch = _transitions(obs, jnp.arange(9), 1.0, obs, True)
    learner = make_dqn(DQNConfig(hidden=(8,), target_update_every=3), obs_dim=2)
    state = learner.init(jax.random.key(1), jnp.zeros(2), 1)
    update = jax.jit(functools.partial(learner.update, jax.random.key(2)))
    copied = state.params  # the target starts as a copy of the online net
    for i in range(1, 7):
        state, _ = update(state, batch)
        if i % 3 == 0:
            copied = state.params
        jax.tree.map(np.testing.assert_array_equal, state.target_params, copied)
    assert int(state.step) == 6


def test_ensemble_config_validation_names_field():
    with pytest.raises(ValueError, match="ensemble"):
        DQNConfig(ensemble=0)


@pytest.mark.parametrize("double", [False, True])
def test_ensemble_members_bootstrap_alone_and_act_on_their_mean(double):
    # Three members, initialised apart: the update's loss is the mean of each member's own
    # DQN (or DDQN) loss against its own target net, and the greedy action is the argmax of
    # the members' mean Q, which here differs from some member's own argmax.
    config = DQNConfig(hidden=(16,), gamma=0.9, double=double, ensemble=3)
    state, (obs, action, reward, next_obs), metrics = _update_with_disagreeing_nets(config)

    def member(params, i):
        """Member i's params, as a lone QNetwork's."""
        stacked = params["params"]["members"]
        return {"params": jax.tree.map(lambda x: x[i], stacked)}

    def member_loss(i):
        q = lambda params, x: QNetwork(num_actions=9, hidden=(16,)).apply(params, x)  # noqa: E731
        online, target = member(state.params, i), member(state.target_params, i)
        q_next_target = np.asarray(q(target, next_obs))
        a_next = np.argmax(q(online, next_obs) if double else q_next_target, axis=-1)
        target_value = reward + 0.9 * q_next_target[np.arange(64), a_next]
        return np.mean(np.square(target_value - np.asarray(q(online, obs))[np.arange(64), action]))

    member_losses = [member_loss(i) for i in range(3)]
    assert np.ptp(member_losses) > 1e-2 * np.mean(member_losses)  # members differ
    np.testing.assert_allclose(float(metrics["loss"]), np.mean(member_losses), rtol=1e-5)

    learner = make_dqn(config, obs_dim=3)
    members_q = [
        np.asarray(QNetwork(num_actions=9, hidden=(16,)).apply(member(state.params, i), obs))
        for i in range(3)
    ]
    greedy = np.asarray(learner.policy(state, obs))
    np.testing.assert_array_equal(greedy, np.argmax(np.mean(members_q, axis=0), axis=-1))
    assert np.mean(greedy != np.argmax(members_q[0], axis=-1)) > 0.1


def test_weighted_update_weights_each_transitions_loss_and_reports_its_td_error():
    config = DQNConfig(hidden=(16,), gamma=0.9)
    state, (obs, action, reward, next_obs), plain = _update_with_disagreeing_nets(config)
    learner = make_dqn(config, obs_dim=3)
    batch = _transitions(obs, action, reward, next_obs, False)
    weights = jnp.linspace(0.0, 1.0, 64)
    _, metrics = jax.jit(learner.update)(jax.random.key(3), state, batch, weights)
    _, ones = jax.jit(learner.update)(jax.random.key(3), state, batch, jnp.ones(64))
    td_abs = np.asarray(metrics["td_abs"])
    assert td_abs.shape == (64,) and "td_abs" not in plain  # scalar metrics without weights
    np.testing.assert_allclose(float(plain["loss"]), np.mean(td_abs**2), rtol=1e-5)
    np.testing.assert_allclose(float(ones["loss"]), float(plain["loss"]), rtol=1e-6)
    np.testing.assert_allclose(float(metrics["loss"]), np.mean(weights * td_abs**2), rtol=1e-5)


@pytest.mark.parametrize("double, dueling", [(False, False), (True, True)])
def test_distributional_probe_chain_gives_expected_returns(double, dueling):
    # The two-step chain of test_probe_two_step_chain_gives_gamma, learnt as distributions over
    # 11 returns from -2 to 2: the expected returns are Q(s1, .) = 1 and Q(s0, .) = gamma = 0.5,
    # and the greedy policy follows the expected return of an action-dependent reward.
    s0, s1, batch = _two_step_chain()
    config = dataclasses.replace(
        SMALL, atoms=11, v_min=-2.0, v_max=2.0, double=double, dueling=dueling
    )
    state, metrics = fit(make_dqn(config, obs_dim=2), batch, 800)
    q = dqn.q_values(config)(state.params, jnp.stack([s0, s1]))
    assert q.shape == (2, 9)
    np.testing.assert_allclose(q[1], 1.0, atol=0.05)
    np.testing.assert_allclose(q[0], 0.5, atol=0.05)
    assert np.all(np.isfinite(np.asarray(metrics["loss"])))

    # one step, the rewarded action depends on the sign of obs[0]: 2 if positive else 6
    many = jax.random.normal(jax.random.key(0), (32, 2))
    many_rep = jnp.repeat(many, 9, axis=0)
    action = jnp.tile(jnp.arange(9), 32)
    best = jnp.where(many_rep[:, 0] > 0, 2, 6)
    bandit = _transitions(many_rep, action, (action == best).astype(jnp.float32), many_rep, True)
    learner = make_dqn(config, obs_dim=2)
    state, _ = fit(learner, bandit, 500)
    test_obs = jnp.array([[1.0, 0.3], [2.0, -1.0], [-1.0, 0.5], [-0.7, -0.2]])
    np.testing.assert_array_equal(learner.policy(state, test_obs), [2, 2, 6, 6])


@pytest.mark.parametrize("double", [False, True])
def test_distributional_double_dqn_chooses_by_the_online_expected_return(double):
    # As test_double_dqn_evaluates_the_online_argmax_with_the_target_net, for distributions:
    # the loss is the cross-entropy to the target net's distribution of the action chosen by
    # the target's expected returns (DQN) or by the online net's (DDQN), and these differ.
    config = DQNConfig(hidden=(16,), gamma=0.9, double=double, atoms=21, v_min=-5.0, v_max=5.0)
    state, (obs, action, reward, next_obs), _ = _update_with_disagreeing_nets(config)
    # Fresh nets spread their mass almost evenly; sharpened, the next action's choice matters.
    state = state.replace(target_params=jax.tree.map(lambda x: 4.0 * x, state.target_params))
    batch = _transitions(obs, action, reward, next_obs, False)
    _, metrics = jax.jit(make_dqn(config, obs_dim=3).update)(jax.random.key(3), state, batch)
    net = dqn.q_network(config)
    support = dqn.return_support(config)
    online_next = dqn.q_values(config)(state.params, next_obs)

    def loss_with(selector):
        cross_entropy, _ = losses.categorical_q_learning(
            net.apply(state.params, obs), action, reward, jnp.full(64, 0.9),
            net.apply(state.target_params, next_obs), support, selector,
        )  # fmt: skip
        return float(jnp.mean(cross_entropy))

    by_target, by_online = loss_with(None), loss_with(online_next)
    assert abs(by_target - by_online) > 1e-3 * by_target
    np.testing.assert_allclose(float(metrics["loss"]), by_online if double else by_target, 1e-5)
