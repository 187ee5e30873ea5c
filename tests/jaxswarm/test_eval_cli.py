"""`python -m jaxswarm.eval`: a saved run's policy on its own test layouts scores what eval.json
says; on other obstacles, swarm sizes, layouts and with exploration it writes its own file."""

import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxswarm import eval as eval_cli
from jaxswarm import run as run_cli
from jaxswarm.analysis import load_run

TINY_RUN = [
    "--algo", "dqn", "--method", "ic", "--steps", "40", "--envs", "2", "--seeds", "2",
    "--set", "env.max_steps=60", "--set", "learning_starts=5", "--set", "dqn.batch_size=16",
    "--set", "dqn.hidden=[16, 16]", "--eval-episodes", "4", "--eval-large", "0", "--no-progress",
]  # fmt: skip


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("eval") / "run")
    assert run_cli.main(TINY_RUN + ["--out", out]) == 0
    return out


def _report(folder, name):
    with open(os.path.join(folder, name)) as f:
        return json.load(f)


def test_the_test_layouts_again_give_the_runs_own_scores(run_folder, capsys):
    assert eval_cli.main([run_folder, "--episodes", "4"]) == 0
    line = capsys.readouterr().out.strip()
    assert len(line.splitlines()) == 1 and "eval-obstacles2-robots4-test4.json" in line
    again = _report(run_folder, "eval-obstacles2-robots4-test4.json")
    saved = _report(run_folder, "eval.json")
    assert again["per_seed"] == saved["per_seed"]
    assert again["scripted_success_rate"] == saved["scripted_success_rate"]
    for field in ("success_rate", "ci95", "episodes", "algo", "method", "obstacles"):
        assert field in again


def test_other_obstacles_robots_layouts_and_failures_get_their_own_file(run_folder):
    argv = ["--obstacles", "gate", "--robots", "6", "--failures", "--layout-seed", "7"]
    assert eval_cli.main([run_folder, *argv, "--episodes", "3"]) == 0
    report = _report(run_folder, "eval-obstaclesgate-robots6-failures-seed7x3.json")
    assert (report["obstacles"], report["robots"], report["failures"]) == ("gate", 6, True)
    assert report["layout_seed"] == 7 and report["episodes"] == 3
    assert report["trained_on"] == {"obstacles": "2", "robots": 4}


def test_the_exploring_policy_acts_with_its_noise(run_folder):
    trainer, stacked, _ = load_run(run_folder)
    carry = jax.tree.map(lambda x: x[0], stacked)
    obs = jax.random.normal(jax.random.key(0), (4, 31))
    team = jax.tree.map(lambda x: x[0], carry.team)
    greedy = trainer.policy(carry)(obs, team)
    # After 35 updates epsilon is still near 1: most draws act at random.
    draws = [trainer.exploring_policy(carry)(jax.random.key(k), obs, team) for k in range(8)]
    assert any(not np.array_equal(d, greedy) for d in draws)
    assert all(np.all(jnp.abs(d) <= trainer.config.env.max_wheel_delta) for d in draws)
    assert eval_cli.main([run_folder, "--episodes", "2", "--stochastic"]) == 0
    assert _report(run_folder, "eval-obstacles2-robots4-test2-stochastic.json")["stochastic"]


def test_validation_scores_seeds_overlap_and_epsilon_greedy_acting(run_folder, monkeypatch):
    from benchmarks import validate
    from jaxswarm import evaluation

    # Two seeds, four layouts: some seed solves 3, both solve 1.
    assert validate.overlap([[1, 1, 0, 0], [1, 0, 1, 0]]) == (0.75, 0.25)
    small = evaluation.LayoutSet("validation", 20261216, 0x7A11, 3)
    monkeypatch.setattr(evaluation, "VALIDATION", small)
    assert validate.main([run_folder, "--epsilons", "0.5,1"]) == 0
    record = _report(run_folder, "validation.json")
    assert record["episodes"] == 3 and sorted(record["per_seed"]) == ["0", "1"]
    assert sorted(record["per_seed_epsilon"]) == ["0.5", "1.0"]
    assert record["solved_by_every_seed"] <= record["success_rate"] <= record["solved_by_some_seed"]
    with pytest.raises(SystemExit) as exit_info:  # out of (0, 1]: argparse's usage error
        validate.main([run_folder, "--epsilons", "0"])
    assert exit_info.value.code == 2


def test_failures_counts_the_failed_validation_episodes_that_end_still(run_folder, monkeypatch):
    from benchmarks import failures, validate
    from jaxswarm import evaluation

    small = evaluation.LayoutSet("validation", 20261216, 0x7A11, 3)
    monkeypatch.setattr(evaluation, "VALIDATION", small)
    assert validate.main([run_folder]) == 0
    solved = _report(run_folder, "validation.json")["per_seed"]
    counted = {}
    for threshold in (0.0, float("inf")):  # nothing moves less than 0 m; everything less than inf
        monkeypatch.setattr(failures, "STILL_METRES", threshold)
        assert failures.main([run_folder]) == 0
        counted[threshold] = _report(run_folder, "failures.json")["per_seed"]
    for seed, rate in solved.items():
        failed = counted[0.0][seed]["failures"]
        assert failed == round(3 * (1 - rate))  # the same policies, the same layouts
        assert counted[0.0][seed]["still"] == 0
        assert counted[float("inf")][seed]["still"] == failed
        assert 0 <= counted[float("inf")][seed]["frozen"] <= failed
    if any(row["failures"] for row in counted[0.0].values()):
        assert os.path.isfile(os.path.join(run_folder, "failures.png"))
    assert failures.main([os.path.dirname(run_folder)]) == 2  # not a run folder


def test_a_policy_plays_the_same_layouts_under_mjx_physics(run_folder):
    assert eval_cli.main([run_folder, "--physics", "mjx", "--episodes", "2"]) == 0
    report = _report(run_folder, "eval-obstacles2-robots4-test2-mjx.json")
    assert report["physics"] == "mjx" and set(report["per_seed"]) == {"0", "1"}
    assert eval_cli.main([run_folder, "--physics", "bullet"]) == 2


def test_a_frozen_payload_is_one_that_did_not_move_at_all():
    from benchmarks import failures

    ticks = np.arange(11, dtype=np.float32)[:, None] * np.array([1e-4, 0.0], np.float32)
    still = np.zeros((11, 2), np.float32)
    half = np.concatenate([ticks[:6], np.repeat(ticks[5:6], 5, axis=0)])
    shares = failures.frozen_share(np.stack([still, ticks, half]), window=10)
    np.testing.assert_allclose(shares, [1.0, 0.0, 0.5])
    # Only the last `window` ticks count.
    np.testing.assert_allclose(failures.frozen_share(half[None], window=4), [1.0])
