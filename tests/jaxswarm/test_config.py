import pytest

from jaxswarm.config import TrainConfig, fast_config, override, paper_config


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
        ({"td3.gamma": "1.5"}, "gamma"),
        ({"nonsense": 1}, "nonsense"),
        ({"td3.hidden": "[0, 3]"}, "hidden"),
    ],
)
def test_bad_fields_name_themselves(fields, message):
    with pytest.raises(ValueError, match=message):
        fast_config(**fields)


def test_override_converts_strings_to_the_field_type():
    config = override(
        TrainConfig(), {"num_envs": "8", "td3.hidden": "[32, 32]", "env.failures": "true"}
    )
    assert config.num_envs == 8 and config.td3.hidden == (32, 32) and config.env.failures is True
    assert fast_config().env.reward != "paper"  # the fast preset departs from the paper
