"""The 95% interval over seeds that every "separable" line of docs/RESULTS.md rests on."""

import numpy as np
import pytest

from jaxswarm.evaluation import success_interval


@pytest.mark.parametrize(
    "rates, expected",
    [
        # mean 0.7, sample sd 0.158114, t(4) = 2.776: half width 2.776 * 0.158114 / sqrt(5)
        ([0.5, 0.6, 0.7, 0.8, 0.9], (0.7, 0.7 - 0.196293, 0.7 + 0.196293)),
        # t(2) = 4.303: 0.9 +- 0.248433, clipped at 100%
        ([0.8, 0.9, 1.0], (0.9, 0.9 - 0.248433, 1.0)),
        # t(1) = 12.706: two seeds tell almost nothing, clipped at both ends
        ([0.2, 0.4], (0.3, 0.0, 1.0)),
        # t(9) = 2.262; alternating 0.6 and 0.8 have sd sqrt(0.1 / 9) = 0.105409
        ([0.6, 0.8] * 5, (0.7, 0.7 - 0.075400, 0.7 + 0.075400)),
        ([0.42], (0.42, 0.42, 0.42)),  # one seed: no interval
        ([0.5] * 4, (0.5, 0.5, 0.5)),  # no spread
    ],
)
def test_student_t_interval_by_hand(rates, expected):
    np.testing.assert_allclose(success_interval(rates), expected, atol=2e-6)


def test_beyond_the_table_the_interval_keeps_narrowing_with_seeds():
    rates = np.tile([0.6, 0.8], 20)  # 40 seeds: t(39) ~ 2.023, the table stops at t(30) = 2.042
    mean, low, high = success_interval(rates)
    half = 2.042 * np.std(rates, ddof=1) / np.sqrt(40)
    np.testing.assert_allclose((mean, low, high), (0.7, 0.7 - half, 0.7 + half), atol=1e-9)


def test_the_three_layout_sets_are_fixed_and_share_no_layout():
    import jax

    from jaxswarm import evaluation

    sets = (evaluation.TEST, evaluation.TEST_1000, evaluation.VALIDATION)
    assert [s.size for s in sets] == [100, 1000, 1000]
    data = [np.asarray(jax.random.key_data(evaluation.layout_keys(s))) for s in sets]
    # the paper's 100 test layouts are the ones every committed result was scored on
    np.testing.assert_array_equal(data[0], jax.random.key_data(evaluation.test_keys()))
    np.testing.assert_array_equal(data[0][0], [3131172143, 1844254035])  # as committed
    keys = [{tuple(k) for k in d} for d in data]
    assert [len(k) for k in keys] == [100, 1000, 1000]
    assert not (keys[0] & keys[1] or keys[0] & keys[2] or keys[1] & keys[2])


def _short_episodes():
    """An arena where the scripted controller succeeds on some layouts within a short limit and
    runs out of time on others (a goal disc that reaches to near the starts: they lie 11-14 m
    from its centre), so that outcomes of both kinds and several lengths turn up."""
    from jaxswarm.envs import CollectiveTransport, EnvParams

    env = CollectiveTransport(4, "2")
    params = env.check_params(EnvParams(max_steps=300, goal_radius=11.0))
    return env, params


@pytest.mark.parametrize("stochastic", [False, True])
def test_the_queue_of_outcomes_gives_evaluate_s_success_and_length_for_every_layout(stochastic):
    import jax

    from jaxswarm import evaluation
    from jaxswarm.baseline import scripted_policy

    env, params = _short_episodes()
    keys = evaluation.layout_keys(evaluation.VALIDATION, 13)
    greedy = scripted_policy(params)

    def noisy(key, obs, team):  # a stochastic policy: its keys must follow the episode
        return greedy(obs, team) + 0.5 * jax.random.normal(key, (obs.shape[0], 2))

    policy = noisy if stochastic else greedy
    full = jax.jit(lambda k: evaluation.evaluate(env, params, policy, k, stochastic))(keys)
    # 4 slots for 13 layouts: most slots play several layouts one after another
    queued = jax.jit(lambda k, c: evaluation.outcomes(env, params, policy, k, stochastic, 4, c))
    both = queued(keys, 13)
    np.testing.assert_array_equal(both.success, full.success)
    np.testing.assert_array_equal(both.length, full.length)
    assert 0 < np.sum(full.success) < 13 and len(set(np.asarray(full.length).tolist())) >= 3
    if not stochastic:  # each episode carries the layout it was played on, for its picture
        started = jax.jit(jax.vmap(lambda k: env.reset(k, params)[1].layout))(keys)
        jax.tree.map(np.testing.assert_array_equal, full.layout, started)
    # A padded set plays only its first `count` layouts; the rest stay unplayed.
    part = queued(evaluation.padded(keys[:6], 13), 6)
    np.testing.assert_array_equal(part.success[:6], full.success[:6])
    np.testing.assert_array_equal(part.length[:6], full.length[:6])
    assert not np.any(part.success[6:]) and not np.any(part.length[6:])


def test_a_score_plays_without_the_stall_cut_and_draws_no_route_graph():
    """Scoring reads no reward: the shortest path's graph, drawn with every layout, would cost a
    scoring several times its ticks, so the score plays with the straight route."""
    import jax

    from jaxswarm import evaluation
    from jaxswarm.envs import CollectiveTransport

    env = CollectiveTransport(num_robots=4, obstacles="4")
    trained = env.default_params.replace(stall_limit=200, progress_route="shortest_path")
    scored = evaluation.scoring_params(trained)
    assert scored.stall_limit == 0 and scored.progress_route == "straight"
    assert env.reset(jax.random.key(0), scored)[1].route_graph is None
    assert scored.replace(stall_limit=200, progress_route="shortest_path") == trained
