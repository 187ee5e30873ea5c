"""Layout replay: timed-out start keys kept in a ring, replayed exactly, never by default."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm import layout_replay
from jaxswarm.config import fast_config
from jaxswarm.train import make_train
from tests.jaxswarm.test_train import tiny


def _keys(*seeds):
    return jax.vmap(jax.random.key)(jnp.asarray(seeds))


def _data(keys):
    return np.asarray(jax.random.key_data(keys))


def test_the_ring_keeps_the_start_keys_of_timed_out_episodes_in_order_and_wraps():
    replay = layout_replay.init(_keys(10, 11, 12), capacity=4)
    replay = layout_replay.remember(replay, jnp.array([True, False, True]))
    np.testing.assert_array_equal(np.asarray(replay.failed.data[:2]), _data(_keys(10, 12)))
    assert int(replay.failed.size) == 2 and int(replay.failed.insert_pos) == 2
    replay = replay.replace(episode_keys=jax.random.key_data(_keys(20, 21, 22)))
    replay = layout_replay.remember(replay, jnp.array([True, True, True]))
    # slots 2, 3, then round to 0
    np.testing.assert_array_equal(np.asarray(replay.failed.data), _data(_keys(22, 12, 20, 21)))
    assert int(replay.failed.size) == 4 and int(replay.failed.insert_pos) == 1


def test_draws_replay_only_kept_failures_and_only_once_there_are_some():
    fresh = _keys(0, 1, 2, 3, 4, 5, 6, 7)
    empty = layout_replay.init(_keys(*range(8)), capacity=8)
    drawn = layout_replay.draw(jax.random.key(1), empty, fresh, 0.9)
    np.testing.assert_array_equal(_data(drawn), _data(fresh))
    kept = empty.replace(
        failed=empty.failed.replace(
            data=jax.random.key_data(_keys(*range(100, 108))), size=jnp.int32(2)
        )
    )
    drawn = _data(layout_replay.draw(jax.random.key(1), kept, fresh, 0.9))
    failures = _data(_keys(100, 101))
    replayed = [any(np.array_equal(row, f) for f in failures) for row in drawn]
    assert sum(replayed) >= 4  # 0.9 of 8 draws, for this key 7
    assert all(
        r or np.array_equal(row, f) for r, row, f in zip(replayed, drawn, _data(fresh), strict=True)
    )


def test_a_replayed_episode_starts_exactly_as_the_one_that_timed_out():
    # Every episode times out after 8 ticks; four resets of 4 environments in 35 ticks.
    config = tiny("dqn", "ic", num_envs=4, layout_replay=0.9, **{"env.max_steps": 8})
    trainer = make_train(config)
    carry = jax.jit(lambda k: trainer.run_chunk(trainer.init(k), 35))(jax.random.key(3))
    layouts = carry.layouts
    assert int(layouts.failed.size) == 16
    failed = np.asarray(layouts.failed.data[:16])
    starts = np.asarray(layouts.episode_keys)
    assert any(any(np.array_equal(s, f) for f in failed) for s in starts)
    # Each environment's state is the episode its kept start key draws, 3 ticks on.
    params = trainer.env.check_params(config.env)
    for env_index, start in enumerate(starts):
        _, fresh = trainer.env.reset(jax.random.wrap_key_data(jnp.asarray(start)), params)
        np.testing.assert_array_equal(
            np.asarray(carry.env_state.layout.cylinders[env_index]),
            np.asarray(fresh.layout.cylinders),
        )
    assert carry.env_state.time.tolist() == [3, 3, 3, 3]


@pytest.mark.parametrize(
    "field, carried", [("layout_replay", "layouts"), ("stuck_starts", "stuck")]
)
def test_off_by_default_and_a_bad_probability_is_named(field, carried):
    """Layout replay and stuck starts (tests/jaxswarm/test_stuck_starts.py), the two ways a
    new training episode may start other than fresh."""
    assert getattr(fast_config(), field) == 0.0
    trainer = make_train(tiny("dqn", "ic"))
    assert getattr(jax.eval_shape(trainer.init, jax.random.key(0)), carried) is None
    with pytest.raises(ValueError, match=rf"{field}=1\.0 is out of range; allowed \[0, 1\)"):
        fast_config(**{field: 1.0})
    with pytest.raises(ValueError, match=f"{field}_size=2 is out of range"):
        fast_config(num_envs=4, **{f"{field}_size": 2})
