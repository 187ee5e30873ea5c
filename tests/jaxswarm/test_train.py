"""The training loop: every algorithm and method runs, seeds differ, keys repeat, resume exact."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm import checkpoint, evaluation
from jaxswarm.config import fast_config
from jaxswarm.envs import discrete_to_wheel_delta
from jaxswarm.learners import make_gsp
from jaxswarm.train import evaluate_carry, make_train

TINY = {
    "num_envs": 2,
    "learning_starts": 10,
    "total_ticks": 60,
    "env.max_steps": 40,  # episodes end inside the run: resets and terminal bookkeeping run too
    "gsp.batch_size": 8,
}


def tiny(algo, method, **extra):
    fields = dict(TINY, algo=algo, method=method)
    fields[f"{algo}.batch_size"] = 16
    fields[f"{algo}.buffer_size"] = 2000
    fields[f"{algo}.hidden"] = (16, 16)
    fields["gsp.hidden"] = (8, 8)
    fields.update(extra)
    return fast_config(**fields)


def _as_arrays(tree):
    """Leaves as NumPy arrays, typed keys as their raw data."""
    return jax.tree.leaves(
        jax.tree.map(
            lambda x: np.asarray(
                jax.random.key_data(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key) else x
            ),
            tree,
        )
    )


def leaves_equal(a, b):
    return all(np.array_equal(x, y) for x, y in zip(_as_arrays(a), _as_arrays(b), strict=True))


# Every algorithm and every method at least once, in four compilations.
@pytest.mark.parametrize(
    "algo,method", [("dqn", "gsp"), ("ddqn", "ic"), ("ddpg", "gk"), ("td3", "gsp")]
)
def test_end_to_end_two_seeds(algo, method):
    trainer = make_train(tiny(algo, method))
    keys = jax.vmap(jax.random.key)(jnp.arange(2))
    carry = jax.jit(jax.vmap(trainer.train))(keys)
    chex.assert_tree_all_finite(carry.learner.params)
    assert np.all(np.asarray(carry.tick) == 60)
    # 60 ticks of 2 envs with 40-tick episodes: each seed finished at least 2 episodes
    assert np.all(np.asarray(carry.episodes) >= 2)
    # every robot of every env stored a transition each tick (no failures here)
    assert np.all(np.asarray(carry.replay.size) == 60 * 2 * 4)
    assert np.all(np.asarray(carry.stats.updates) == 60 - 10)
    # different seeds: different network inits and different layouts
    first = jax.tree.leaves(carry.learner.params)[0]
    assert not np.array_equal(np.asarray(first[0]), np.asarray(first[1]))
    assert not np.array_equal(
        np.asarray(carry.env_state.payload_pos[0]), np.asarray(carry.env_state.payload_pos[1])
    )


def test_same_key_is_bit_identical_and_compiles_once():
    trainer = make_train(tiny("td3", "ic"))
    chunk = jax.jit(chex.assert_max_traces(lambda c: trainer.run_chunk(c, 20), n=1))
    init = jax.jit(trainer.init)
    a = chunk(chunk(init(jax.random.key(3))))
    b = chunk(chunk(init(jax.random.key(3))))
    assert leaves_equal(a, b)


def test_resume_from_checkpoint_equals_uninterrupted(tmp_path):
    trainer = make_train(tiny("ddqn", "gsp"))
    init = jax.jit(trainer.init)
    chunk = jax.jit(lambda c: trainer.run_chunk(c, 25))
    straight = chunk(chunk(init(jax.random.key(5))))
    first = chunk(init(jax.random.key(5)))
    checkpoint.save(str(tmp_path / "ckpt"), 25, first)
    restored = checkpoint.restore(str(tmp_path / "ckpt"), init(jax.random.key(99)))
    assert leaves_equal(restored, first)
    resumed = chunk(restored)
    assert leaves_equal(resumed, straight)


def _run_with_every_robot_failing(algo, method, failure_max_tick, ticks=30):
    """A trained carry after `ticks` ticks of 8 robots that all draw a failure by that tick."""
    config = tiny(
        algo,
        method,
        **{
            "num_robots": 8,
            "env.failures": True,
            "env.failure_probability": 1.0,
            "env.failure_max_tick": failure_max_tick,
            "env.max_steps": 1000,
        },
    )
    trainer = make_train(config)
    return jax.jit(lambda k: trainer.run_chunk(trainer.init(k), ticks))(jax.random.key(0))


def test_failed_robots_store_no_transitions():
    carry = _run_with_every_robot_failing("td3", "gk", failure_max_tick=0)
    # floor(0.75 * 8) = 6 robots fail at tick 0 in every env: 2 of 8 store, 30 ticks, 2 envs
    assert int(carry.replay.size) == 30 * 2 * 2


def test_a_failing_robots_last_transition_is_not_stored():
    # Failures at ticks 0..20 in a 30-tick run: a robot failing at tick f grips for ticks
    # 0..f-1, so it stores the f-1 transitions whose both ends it gripped at.
    carry = _run_with_every_robot_failing("dqn", "ic", failure_max_tick=20)
    assert int(carry.episodes) == 0  # no reset: the failure ticks below are the run's
    fail_tick = np.asarray(carry.env_state.fail_tick)
    expected = np.where(fail_tick > 30, 30, np.maximum(fail_tick - 1, 0))
    assert np.any((fail_tick > 0) & (fail_tick <= 20))  # some failures come mid-run
    assert int(carry.replay.size) == expected.sum()


def test_greedy_evaluation_of_an_untrained_carry_runs_to_the_time_limit():
    # Shapes and the time limit only: what success counts is checked in tests/jaxswarm/test_cli
    # (the scripted controller's 100%) and tests/envs/test_episode.
    trainer = make_train(tiny("td3", "gsp"))
    carry = jax.jit(trainer.init)(jax.random.key(0))
    keys = jax.random.split(jax.random.key(1), 3)
    result = jax.jit(lambda c: evaluate_carry(trainer, c, keys))(carry)
    assert result.success.shape == (3,) and result.payload_path.shape == (3, 40, 2)
    # 40 ticks cannot carry the payload 10 m: every episode is truncated, none succeeds
    np.testing.assert_array_equal(result.length, 40)
    assert not np.asarray(result.success).any()


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["dqn", "ddqn", "ddpg", "td3"])
@pytest.mark.parametrize("method", ["ic", "gk", "gsp"])
def test_every_algorithm_with_every_method(algo, method):
    trainer = make_train(tiny(algo, method))
    carry = jax.jit(trainer.train)(jax.random.key(0))
    chex.assert_tree_all_finite(carry.learner.params)
    assert int(carry.replay.size) == 60 * 2 * 4 and int(carry.stats.updates) == 50


def test_terminal_transitions_can_be_dropped_as_the_authors_did():
    # a goal radius that covers the whole arena: every first tick terminates
    keep = make_train(tiny("ddqn", "ic", **{"env.goal_radius": 30.0}))
    drop = make_train(tiny("ddqn", "ic", **{"env.goal_radius": 30.0, "store_terminal": False}))
    run = lambda t: jax.jit(lambda k: t.run_chunk(t.init(k), 5))(jax.random.key(0))
    kept, dropped = run(keep), run(drop)
    assert int(kept.replay.size) == 5 * 2 * 4
    assert np.asarray(kept.replay.data.terminated[:40]).all()  # the goal ends bootstrapping
    assert int(dropped.replay.size) == 0
    # The mean-reward statistic counts the robot-ticks its sum covers, stored or not.
    assert int(kept.stats.attached_ticks) == int(dropped.stats.attached_ticks) == 5 * 2 * 4
    assert float(kept.stats.reward) == float(dropped.stats.reward)


# ---------------------------------------------------------------------------------------------
# What the loop stores, checked tick by tick against the environment stepped by hand.

STEPPED_TICKS = 11  # with 5-tick episodes: truncations at ticks 4 and 9


@pytest.fixture(scope="module")
def stepped():
    """A tiny DQN run with the paper's GSP form, one tick at a time: (trainer, carries), the
    carry before every tick and after the last. Episodes of 5 ticks end in truncation."""
    config = tiny(
        "dqn",
        "gsp",
        # Random actions turn the aggregate only ~1e-4 rad per tick: fast wheels and a large
        # label scale make labels of 0.1 to 1 (and some clipped), which a wrong sign, scale or
        # tick cannot match.
        gsp_label_scale=10_000.0,
        **{
            "env.max_steps": 5,
            "env.max_wheel_delta": 3.0,
            "gsp.mode": "ddpg_paper",
            "gsp.buffer_size": 500,
        },
    )
    trainer = make_train(config)
    one_tick = jax.jit(lambda c: trainer.run_chunk(c, 1))
    carries = [jax.jit(trainer.init)(jax.random.key(7))]
    for _ in range(STEPPED_TICKS):
        carries.append(one_tick(carries[-1]))
    return trainer, carries


def _by_hand(trainer, before, env_index, actions):
    """The environment stepped by hand from `before`'s state with the stored actions."""
    env, config = trainer.env, trainer.config
    params = env.check_params(config.env).replace(gate_opening=before.gate_opening)
    state = jax.tree.map(lambda x: x[env_index], before.env_state)
    delta = discrete_to_wheel_delta(actions, params.max_wheel_delta)
    obs, next_state, _, terminated, truncated, _ = env.step_no_reset(state, delta, params)
    return obs, state, next_state, terminated, truncated, env.team_view(next_state, params)


def _rows(buffer_data, start, count):
    return jax.tree.map(lambda x: np.asarray(x[start : start + count]), buffer_data)


def test_gsp_stores_the_broadcast_before_the_step_with_the_heading_change_over_it(stepped):
    trainer, carries = stepped
    config, num_envs, num_robots = trainer.config, trainer.config.num_envs, 4
    gsp = make_gsp(config.gsp, num_robots)
    turned = 0
    for t in range(STEPPED_TICKS):
        before, after = carries[t], carries[t + 1]
        samples = _rows(after.gsp.buffer.data, t * num_envs, num_envs)
        replay = _rows(after.replay.data, t * num_envs * num_robots, num_envs * num_robots)
        np.testing.assert_array_equal(samples.inputs, before.team.broadcast)
        for e in range(num_envs):
            robots = slice(e * num_robots, (e + 1) * num_robots)
            _, state, next_state, terminated, _, team = _by_hand(
                trainer, before, e, replay.action[robots]
            )
            # The label: the aggregate's turn over this tick, counter-clockwise positive.
            turn = np.angle(np.exp(1j * (next_state.payload_angle - state.payload_angle)))
            label = np.clip(turn * config.gsp_label_scale, -1.0, 1.0)
            np.testing.assert_allclose(samples.label[e], label, atol=5e-3)  # f32 angles
            turned += abs(label) > 0.05
            np.testing.assert_allclose(samples.next_inputs[e], team.broadcast, rtol=1e-5)
            assert samples.terminated[e] == bool(terminated)
            # Every robot's input ends with the prediction GSP acted with ...
            np.testing.assert_array_equal(replay.obs[robots, -1], samples.prediction[e])
            # ... and its next input with the deterministic prediction of the state reached.
            next_prediction = gsp.predict(before.gsp, team.broadcast[None])[0]
            np.testing.assert_allclose(replay.next_obs[robots, -1], next_prediction, atol=1e-6)
        # The paper's form explores: what the robots saw is not the deterministic prediction.
        deterministic = np.asarray(gsp.predict(before.gsp, before.team.broadcast))
        assert not np.allclose(samples.prediction, deterministic)
    assert turned >= STEPPED_TICKS  # labels far from 0 on most ticks: the check has teeth


def test_truncated_transitions_bootstrap_from_the_state_reached(stepped):
    trainer, carries = stepped
    num_envs, num_robots = trainer.config.num_envs, 4
    truncations = 0
    for t in range(STEPPED_TICKS):
        before, after = carries[t], carries[t + 1]
        replay = _rows(after.replay.data, t * num_envs * num_robots, num_envs * num_robots)
        for e in range(num_envs):
            robots = slice(e * num_robots, (e + 1) * num_robots)
            final_obs, _, _, terminated, truncated, _ = _by_hand(
                trainer, before, e, replay.action[robots]
            )
            np.testing.assert_array_equal(replay.terminated[robots], bool(terminated))
            np.testing.assert_allclose(replay.next_obs[robots, :-1], final_obs, atol=1e-5)
            if truncated:
                truncations += 1
                assert not replay.terminated[robots].any()  # a time limit is not a terminal
                # the next episode's first observation is another one: it must not be stored
                assert not np.allclose(after.obs[e], final_obs, atol=1e-3)
    assert truncations == 2 * num_envs


def test_gate_curriculum_opens_new_episodes_at_the_stage_just_reached():
    config = tiny(
        "dqn",
        "ic",
        obstacles="gate",
        learning_starts=1000,  # only the environment matters here
        gate_every=2,
        gate_shrink=2.0,
        **{"env.max_steps": 3},
    )
    trainer = make_train(config)
    one_tick = jax.jit(lambda c: trainer.run_chunk(c, 1))
    carry = jax.jit(trainer.init)(jax.random.key(0))

    def opening_of(layout):  # the gap between the gate's lower and upper piece, metres
        return np.asarray(layout.gate_lo[..., 1, 1] - layout.gate_hi[..., 0, 1])

    np.testing.assert_allclose(opening_of(carry.env_state.layout), 9.7, atol=1e-5)
    seen = []
    for _ in range(12):
        carry = one_tick(carry)
        stage = int(carry.episodes) // 2
        expected = max(9.7 - 2.0 * stage, 4.0)
        np.testing.assert_allclose(float(carry.gate_opening), expected, atol=1e-5)
        new = np.asarray(carry.env_state.time) == 0  # envs whose episode started this tick
        if new.any():
            # both environments end together every 3 ticks, and open at the new stage
            np.testing.assert_allclose(opening_of(carry.env_state.layout)[new], expected, atol=1e-5)
            seen.append(round(expected, 1))
    assert seen == [7.7, 5.7, 4.0, 4.0]


def test_n_step_replay_holds_discounted_sums_of_the_one_step_rows():
    # Before learning starts the replay does not change the actions: both runs act alike.
    fields = {"learning_starts": 100, "env.max_steps": 4}
    one = make_train(tiny("ddqn", "ic", **fields))
    two = make_train(tiny("ddqn", "ic", n_step=2, **fields))
    run = lambda t: jax.jit(lambda k: t.run_chunk(t.init(k), 6))(jax.random.key(3))
    single, double = run(one).replay, run(two).replay
    actors, gamma = 2 * 4, one.config.learner.gamma
    # Ticks 0..5 with 4-tick episodes: the 2-step rows start at ticks 0..4; those of tick 3
    # are cut to one step by the time limit, and the ones of tick 4 start a new episode.
    assert int(double.size) == int(single.size) - actors
    r1, r2 = np.asarray(single.data.reward), np.asarray(double.data.reward)
    steps = np.asarray(double.data.num_steps)
    for t in (0, 1, 2, 4):
        rows = slice(t * actors, (t + 1) * actors)
        after = slice((t + 1) * actors, (t + 2) * actors)
        np.testing.assert_allclose(r2[rows], r1[rows] + gamma * r1[after], rtol=1e-5)
        np.testing.assert_array_equal(steps[rows], 2)
        np.testing.assert_array_equal(
            np.asarray(double.data.next_obs[rows]), np.asarray(single.data.next_obs[after])
        )
    cut = slice(3 * actors, 4 * actors)
    np.testing.assert_array_equal(r2[cut], r1[cut])
    np.testing.assert_array_equal(steps[cut], 1)
    np.testing.assert_array_equal(
        np.asarray(double.data.next_obs[cut]), np.asarray(single.data.next_obs[cut])
    )


def test_greedy_policy_acts_with_the_polyak_average_of_the_params():
    tau = 0.25
    trainer = make_train(
        tiny("dqn", "ic", learning_starts=2, policy_ema_tau=tau, **{"dqn.lr": 0.05})
    )
    one_tick = jax.jit(lambda c: trainer.run_chunk(c, 1))
    carry = jax.jit(trainer.init)(jax.random.key(1))
    average = carry.learner.params
    for _ in range(5):
        carry = one_tick(carry)
        average = jax.tree.map(lambda a, p: (1 - tau) * a + tau * p, average, carry.learner.params)
    chex.assert_trees_all_close(carry.policy_ema, average, rtol=1e-6)
    assert not leaves_equal(carry.policy_ema, carry.learner.params)  # it lags the params
    # The greedy policy is the averaged network's: the same as a carry whose own params are
    # the average and which keeps none.
    team = jax.tree.map(lambda x: x[0], carry.team)
    obs = jax.random.normal(jax.random.key(2), (4, 31))  # one team of 4 robots
    as_own = carry.replace(learner=carry.learner.replace(params=average), policy_ema=None)
    np.testing.assert_array_equal(
        trainer.policy(carry)(obs, team), trainer.policy(as_own)(obs, team)
    )


def test_select_keeps_the_best_scoring_policy_and_the_greedy_policy_acts_with_it():
    trainer = make_train(
        tiny(
            "td3",
            "gsp",
            learning_starts=2,
            select_every=1,
            select_layouts=3,
            **{"td3.actor_lr": 0.05},
        )
    )
    select = jax.jit(trainer.select)
    five_ticks = jax.jit(lambda c: trainer.run_chunk(c, 5))
    start = jax.jit(trainer.init)(jax.random.key(1))
    first, score = select(start)
    # it scores the policy of the moment on the first layouts of the selection set
    keys = evaluation.layout_keys(evaluation.SELECTION, 3)
    assert float(score) == float(np.mean(evaluate_carry(trainer, start, keys).success))
    assert float(first.chosen.score) == float(score) and int(first.chosen.tick) == 0
    # and leaves training alone
    later = five_ticks(first)
    assert leaves_equal(later.learner, five_ticks(start).learner)
    assert not leaves_equal(later.learner.params, first.chosen.params)

    # A kept policy that scored better stays; one that scored worse, or the same, is replaced.
    unbeaten, _ = select(later.replace(chosen=later.chosen.replace(score=jnp.float32(2.0))))
    assert leaves_equal(unbeaten.chosen.params, first.chosen.params)
    assert int(unbeaten.chosen.tick) == 0
    beaten, now = select(later.replace(chosen=later.chosen.replace(score=jnp.float32(-1.0))))
    tied, _ = select(later.replace(chosen=later.chosen.replace(score=now)))
    for replaced in (beaten, tied):
        assert leaves_equal(replaced.chosen.params, later.learner.params)
        assert leaves_equal(replaced.chosen.gsp_params, later.gsp.params)
        assert int(replaced.chosen.tick) == 5

    # The greedy policy acts with the chosen params, GSP's included, not the last iterate's.
    team = jax.tree.map(lambda x: x[0], later.team)
    obs = jax.random.normal(jax.random.key(2), (4, 31))  # one team of 4 robots
    as_own = unbeaten.replace(
        learner=unbeaten.learner.replace(params=first.chosen.params),
        gsp=unbeaten.gsp.replace(params=first.chosen.gsp_params),
        chosen=None,
    )
    acting = trainer.policy(unbeaten)(obs, team)
    np.testing.assert_array_equal(acting, trainer.policy(as_own)(obs, team))
    assert not np.array_equal(acting, trainer.policy(unbeaten.replace(chosen=None))(obs, team))

    # A carry that was never scored (trained without `select`, as a library user may) acts with
    # its live policy, not with the initial params that fill `chosen` until the first choice.
    unscored = five_ticks(start)
    np.testing.assert_array_equal(
        trainer.policy(unscored)(obs, team),
        trainer.policy(unscored.replace(chosen=None))(obs, team),
    )
    assert not np.array_equal(
        trainer.policy(unscored)(obs, team), trainer.policy(as_own)(obs, team)
    )
