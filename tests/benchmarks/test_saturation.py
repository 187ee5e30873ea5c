"""benchmarks.saturation: a pinned actor is reported stuck, a fresh one is not."""

import json

import jax

from benchmarks import saturation
from jaxswarm import evaluation
from jaxswarm.config import fast_config
from jaxswarm.train import make_train


def _pinned(carry):
    """The carry with its actor's output bias at 30, so every action is at the bound."""
    params = jax.tree.map(lambda x: x, carry.learner.params)
    mlp = params["actor"]["params"]["MLP_0"]
    last = max(k for k in mlp if k.startswith("Dense_"))
    mlp[last]["bias"] = mlp[last]["bias"] + 30.0
    return carry.replace(learner=carry.learner.replace(params=params))


def test_a_pinned_actor_counts_as_saturated_and_a_fresh_one_does_not():
    config = fast_config(algo="td3", method="ic", num_envs=2, **{"td3.hidden": (16, 16)})
    trainer = make_train(config)
    fresh = jax.jit(trainer.init)(jax.random.key(0))
    keys = evaluation.layout_keys(evaluation.VALIDATION, 2)
    count = jax.jit(lambda c: saturation.pinned_actions(trainer, c, keys, 20))
    saturated, pinned, played = (int(n) for n in count(_pinned(fresh)))
    assert played == 2 * 20 * config.num_robots * 2  # no episode ends in 20 ticks
    assert saturated == pinned == played
    saturated, pinned, played = (int(n) for n in count(fresh))
    assert saturated == pinned == 0 and played > 0


def test_cli_refuses_a_folder_without_checkpoints(tmp_path, capsys):
    assert saturation.main([str(tmp_path)]) == 2
    assert "no checkpoints/" in capsys.readouterr().err
    assert saturation.main([str(tmp_path), "--ticks", "0"]) == 2
    assert "--ticks 0" in capsys.readouterr().err


def test_at_init_measures_each_seeds_untrained_actor_from_config_json_alone(tmp_path, capsys):
    config = fast_config(algo="td3", method="ic", num_envs=2, **{"td3.hidden": (16, 16)})
    saved = {"config": config.to_dict(), "seeds": 2, "first_seed": 3}
    (tmp_path / "config.json").write_text(json.dumps(saved))
    assert saturation.main([str(tmp_path), "--at-init", "--layouts", "2", "--ticks", "5"]) == 0
    record = json.loads((tmp_path / "saturation_at_init.json").read_text())
    assert record["actors"] == "as each run began"
    assert list(record["per_seed"]) == ["3", "4"]
    # A fresh actor's last layer is scaled down (Lillicrap's init): nothing near the bound.
    assert all(row["saturated_share"] == 0.0 for row in record["per_seed"].values())
    assert "seed 4: 0% of actions saturated" in capsys.readouterr().out
    # Without --at-init the same folder is refused: there is no trained policy to measure.
    assert saturation.main([str(tmp_path)]) == 2
