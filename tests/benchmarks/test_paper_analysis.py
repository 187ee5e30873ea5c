"""The figures and analyses, from a real (tiny) trained cell run through the grid's own runner."""

import json
import os
import types

import numpy as np
import pytest

from benchmarks.paper import analyses, cells, figures, records, report, running
from jaxswarm.run import main as run_main
from tests.drawing import SPARSE, assert_drawn

TINY_SETS = {
    "num_envs": 2,
    "learning_starts": 10,
    "env.max_steps": 40,
    "td3.batch_size": 16,
    "td3.buffer_size": 2000,
    "td3.hidden": "[16, 16]",
    "gsp.hidden": "[8, 8]",
    "gsp.batch_size": 8,
}


def tiny_runner(argv):
    for key, value in TINY_SETS.items():
        argv = argv + ["--set", f"{key}={value}"]
    return run_main(argv + ["--eval-episodes", "4", "--eval-large", "3"])


@pytest.fixture(scope="module")
def finished_gsp_cell(tmp_path_factory):
    root = str(tmp_path_factory.mktemp("paper"))
    c = {cell["name"]: cell for cell in cells.grid()}[analyses.GSP_2]
    record = running.run_cell(c, root, ticks=60, seeds=2, runner=tiny_runner)
    return root, record


def test_figures_and_analyses_from_a_finished_cell(finished_gsp_cell, tmp_path):
    root, record = finished_gsp_cell
    assert len(record["curve"]) == 1 and len(record["curve"][0]["per_seed"]) == 2
    assert record["episodes_1000"] == 3 and sorted(record["per_seed_1000"]) == ["0", "1"]
    figure_dir, analysis_path = str(tmp_path / "figures"), str(tmp_path / "analysis.json")
    found = analyses.make_figures(
        records.load_results(root), root, figure_dir, analysis_path, sizes=(5,)
    )
    names = ("gsp_probe.png", "trajectories_2.png", "roles.png", "curves_td3_ic_gk_gsp.png")
    for name in names + ("time_to_learn_2.png",):
        assert_drawn(os.path.join(figure_dir, name), SPARSE)
    assert not os.path.exists(os.path.join(figure_dir, "trajectories_gate.png"))  # cell not run
    assert json.load(open(analysis_path)) == found
    transfer = found["transfer"]["TD3-GSP"]
    assert sorted(transfer) == ["5"] and all(len(t["per_seed"]) == 2 for t in transfer.values())
    # every test episode has exactly one leader, per seed
    assert [sum(seed) for seed in found["roles"]["GSP"]] == [100, 100]
    assert len(found["leader_share"]["GSP"]["per_seed"]) == 2
    assert [row["seed"] for row in found["failures"]["TD3-GSP"]] == [0, 1]
    assert len(found["probe_impact"]["per_seed"][0]) == 4
    text = report.render_results(records.load_results(root), found, [("roles.png", "roles")])
    assert "| TD3-GSP |" in text and "5 robots" in text
    assert "- GSP: seed 0:" in text
    assert "| TD3-GSP | 0 |" in text
    assert "![roles](figures/roles.png)" in text


def test_table2_success_is_split_by_the_failures_each_layout_draws(tmp_path):
    never = 99
    fail_tick = np.array([[never, never, never], [5, never, never], [7, 3, never], [1, never, 2]])
    result = types.SimpleNamespace(
        success=np.array([[1, 0, 1, 0], [1, 1, 0, 0]], bool)  # (seeds, episodes)
    )
    groups = analyses.success_by_failures(result, fail_tick, never)
    assert groups == {
        "0": {"episodes": 1, "per_seed": [1.0, 1.0]},
        "1": {"episodes": 1, "per_seed": [0.0, 1.0]},
        "2": {"episodes": 2, "per_seed": [0.5, 0.0]},
    }
    by_obstacles = {"2": {"IC": groups, "GSP": groups}}
    path = str(tmp_path / "failures.png")
    figures.save_failures_plot(path, by_obstacles)
    assert_drawn(path)
    text = report.render_results({}, {"table2_failures": by_obstacles})
    assert "| obstacles | robots drawn to fail | test layouts | IC | GSP |" in text
    assert "| 2 | 2 | 2 | 25 | 25 |" in text


def test_the_test_layouts_draw_the_papers_capped_failures():
    from jaxswarm.envs import CollectiveTransport, layouts

    env = CollectiveTransport(num_robots=8, obstacles="2")
    params = env.default_params.replace(failures=True)
    drawn = np.sum(np.asarray(analyses.layout_fail_ticks(env, params)) != layouts.NEVER, -1)
    assert drawn.shape == (100,) and drawn.max() <= 6  # floor(0.75 * 8)
    assert 1.5 < drawn.mean() < 2.5  # min(Binomial(8, 0.25), 6) has mean 2.0
