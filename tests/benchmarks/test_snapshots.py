"""benchmarks.snapshots: which snapshot the preset would keep, and the ensemble's policy."""

from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks import snapshots
from jaxswarm import evaluation, methods
from jaxswarm.config import strong_config
from jaxswarm.envs.transport import discrete_to_wheel_delta
from jaxswarm.learners.networks import QNetwork
from jaxswarm.train import make_train


def test_ranked_filters_by_select_every_and_breaks_ties_to_the_later():
    ticks = [1000, 2000, 3000, 4000, 5000]  # chunks of 1000 ticks
    selection = [0.5, 0.9, 0.7, 0.9, 0.1]
    # every chunk: the two 0.9s, the later first
    rule = SimpleNamespace(chunk_ticks=1000, select_every=1, select_from=0)
    assert snapshots.ranked(rule, selection, ticks) == [3, 1, 2, 0, 4]
    # every 2 chunks: ticks 2000 and 4000, and the last snapshot always
    rule.select_every = 2
    assert snapshots.ranked(rule, selection, ticks) == [3, 1, 4]
    # from tick 3000 on (select_from): tick 4000, and the last
    rule.select_from = 3000
    assert snapshots.ranked(rule, selection, ticks) == [3, 4]


def test_an_ensemble_acts_on_the_mean_q_and_one_member_as_the_runs_own_policy():
    config = strong_config(algo="dqn", method="gk", obstacles="2")
    trainer = make_train(config)
    carry = jax.jit(trainer.init)(jax.random.key(3))
    params = trainer.env.check_params(config.env)
    keys = evaluation.layout_keys(evaluation.VALIDATION, 16)
    obs, states = jax.vmap(lambda k: trainer.env.reset(k, params))(keys)
    teams = jax.vmap(lambda s: trainer.env.team_view(s, params))(states)
    delta = params.max_wheel_delta

    def actions(policy):
        return np.asarray(jax.jit(jax.vmap(policy))(obs, teams))

    own = actions(trainer.policy(carry))
    alone = jax.tree.map(lambda x: x[None], carry.learner.params)
    np.testing.assert_array_equal(actions(snapshots.ensemble_policy(config, alone, delta)), own)
    assert len(np.unique(own.reshape(-1, 2), axis=0)) > 1  # the robots do not all act alike
    # two members: the argmax of the mean of their Q values, which neither one alone gives
    other = jax.jit(trainer.init)(jax.random.key(4)).learner.params
    pair = jax.tree.map(lambda a, b: jnp.stack([a, b]), carry.learner.params, other)
    x = jax.vmap(lambda o, t: methods.policy_input("gk", o, t))(obs, teams)
    network = QNetwork(num_actions=9, hidden=config.dqn.hidden, layer_norm=True)
    q = [network.apply(p, x) for p in (carry.learner.params, other)]
    want = discrete_to_wheel_delta(jnp.argmax(q[0] + q[1], axis=-1), delta)
    np.testing.assert_array_equal(actions(snapshots.ensemble_policy(config, pair, delta)), want)
    for alone_q in q:
        assert not np.array_equal(np.argmax(alone_q, -1), np.argmax(q[0] + q[1], -1))


def test_the_cli_refuses_a_policy_it_cannot_average(capsys):
    assert snapshots.main(["--algo", "td3", "--out", "/nonexistent/x.json"]) == 2
    assert "--algo must be dqn or ddqn" in capsys.readouterr().err


def test_a_study_resumes_only_its_own_settings(tmp_path, capsys):
    out = tmp_path / "study.json"
    out.write_text('{"config": {"algo": "ddqn"}, "seeds": {}}')
    assert snapshots.main(["--seeds", "0", "--out", str(out)]) == 2
    assert "holds a study of other settings" in capsys.readouterr().err
