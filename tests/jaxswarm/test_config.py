import re

import pytest

from jaxswarm.config import TrainConfig, fast_config, override, paper_config, strong_config
from jaxswarm.train import learner_hyperparameters


def test_paper_defaults_match_the_spec():
    config = paper_config()
    assert config.env.max_wheel_delta == 0.1 and config.env.reward == "paper"
    assert config.dqn.gamma == 0.99997 and config.dqn.epsilon_decay == 1e-6
    assert config.td3.twin_critics and config.td3.policy_delay == 2
    assert not config.ddpg.twin_critics
    assert config.ddqn.double and not config.dqn.double
    assert config.gsp.mode == "ddpg_paper" and config.gsp.effective_discount == 0.99


@pytest.mark.parametrize(
    "fields,message",
    [
        ({"algo": "ppo"}, "algo"),
        ({"method": "xx"}, "method"),
        ({"num_robots": 0}, "num_robots"),
        ({"total_ticks": -5}, "total_ticks"),
        ({"td3.gamma": "1.5"}, "td3.gamma=1.5"),
        ({"nonsense": 1}, "nonsense"),
        ({"dqn.nonsense": 1}, "'dqn.nonsense'"),
        ({"td3.hidden": "[0, 3]"}, "td3.hidden="),
        ({"td3.lr_anneal": "2"}, "td3.lr_anneal="),
        ({"dqn.lr": "abc"}, "dqn.lr='abc'"),
    ],
)
def test_bad_fields_name_themselves(fields, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        fast_config(**fields)


def test_override_converts_strings_to_the_field_type():
    config = override(
        TrainConfig(), {"num_envs": "8", "td3.hidden": "[32, 32]", "env.failures": "true"}
    )
    assert config.num_envs == 8 and config.td3.hidden == (32, 32) and config.env.failures is True
    assert fast_config().env.reward != "paper"  # the fast preset departs from the paper


def test_a_learner_can_decide_its_own_learning_rate_annealing():
    updates = 20_000 - 500  # total_ticks - learning_starts, one update per tick
    strong = {algo: strong_config(algo=algo, total_ticks=20_000) for algo in ("dqn", "td3")}
    assert learner_hyperparameters(strong["dqn"]).lr_anneal_steps == updates  # the run's choice
    assert learner_hyperparameters(strong["td3"]).lr_anneal_steps is None  # TD3's own
    back_on = override(strong["td3"], {"td3.lr_anneal": "true"})
    assert learner_hyperparameters(back_on).lr_anneal_steps == updates
    only_td3 = paper_config(total_ticks=20_000, learning_starts=500, **{"td3.lr_anneal": True})
    assert learner_hyperparameters(only_td3).lr_anneal_steps == updates
    assert learner_hyperparameters(override(only_td3, {"algo": "ddpg"})).lr_anneal_steps is None


def test_the_strong_preset_gives_td3_its_own_route_and_a_set_still_wins():
    from jaxswarm.config import strong_config

    assert strong_config(algo="td3").env.progress_route == "gate_opening"
    for algo in ("dqn", "ddqn", "ddpg"):
        assert strong_config(algo=algo).env.progress_route == "shortest_path", algo
    # brax's trainers take the preset's environment without naming an algorithm
    assert strong_config().env.progress_route == "shortest_path"
    shortest = strong_config(algo="td3", **{"env.progress_route": "shortest_path"})
    assert shortest.env.progress_route == "shortest_path"
    assert shortest.env.observed_proximity == "linear"  # the rest of TD3's environment as all's


def test_the_strong_preset_widens_td3s_exploration_only():
    assert strong_config(algo="td3").td3.gaussian_std == 0.3  # strong-td3-gsp-4-std03
    assert strong_config(algo="ddpg").ddpg.gaussian_std == 0.2  # 0.3 / 0.1: -8 / -27 (std03, 01)
    assert fast_config().td3.gaussian_std == 0.2
    assert strong_config(**{"td3.gaussian_std": 0.1}).td3.gaussian_std == 0.1  # a --set still wins


def test_the_strong_preset_gives_gsp_the_papers_batch_but_for_ddpg_and_fast_keeps_its_own():
    assert strong_config().gsp.batch_size == 100 == paper_config().gsp.batch_size
    assert (
        strong_config(algo="dqn").gsp.batch_size == 100 == strong_config(algo="td3").gsp.batch_size
    )
    assert strong_config(algo="ddpg").gsp.batch_size == 256  # DDPG's GSP collapsed at 100
    assert fast_config().gsp.batch_size == 256
    assert strong_config(**{"gsp.batch_size": 64}).gsp.batch_size == 64  # a --set still wins
