"""The training loop: every algorithm and method runs, seeds differ, keys repeat, resume exact."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm import checkpoint
from jaxswarm.config import fast_config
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


def test_greedy_evaluation_runs_and_reports_rates():
    trainer = make_train(tiny("td3", "gsp"))
    carry = jax.jit(trainer.init)(jax.random.key(0))
    keys = jax.random.split(jax.random.key(1), 3)
    result = jax.jit(lambda c: evaluate_carry(trainer, c, keys))(carry)
    assert result.success.shape == (3,)
    assert np.all((np.asarray(result.length) >= 1) & (np.asarray(result.length) <= 40))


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
    assert int(dropped.replay.size) == 0
    # The mean-reward statistic counts the robot-ticks its sum covers, stored or not.
    assert int(kept.stats.attached_ticks) == int(dropped.stats.attached_ticks) == 5 * 2 * 4
    assert float(kept.stats.reward) == float(dropped.stats.reward)
