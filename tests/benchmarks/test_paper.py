"""The paper grid's bookkeeping, with a stand-in for training (no experiment runs here)."""

import json
import os

import pytest

from benchmarks import strong
from benchmarks.paper import __main__ as cli
from benchmarks.paper import cells, claims, figures, records, report, running
from jaxswarm import run


def fake_runner(calls, rate=0.5, **report):
    def runner(argv):
        calls.append(argv)
        out = argv[argv.index("--out") + 1]
        os.makedirs(os.path.join(out, "checkpoints"), exist_ok=True)
        if "--resume" not in argv:  # the config a real run writes, which a resume compares
            args = run.build_parser().parse_args(argv)
            config = {"config": run.make_config(args).to_dict(), "seeds": args.seeds}
            config["first_seed"] = args.seed
            json.dump(config, open(os.path.join(out, "config.json"), "w"))
        with open(os.path.join(out, "metrics.jsonl"), "w") as f:
            f.write(json.dumps({"tick": 5, "wall_s": 1.0}) + "\n")
            f.write(json.dumps({"tick": 10, "wall_s": 2.0, "eval_per_seed": [rate] * 3}) + "\n")
        json.dump(
            {
                "success_rate": rate,
                "ci95": [rate - 0.1, rate + 0.1],
                "per_seed": {"0": rate, "1": rate, "2": rate},
                "episodes": 100,
                "scripted_success_rate": 0.88,
                "train_wall_s": 12.0,
                **report,
            },
            open(os.path.join(out, "eval.json"), "w"),
        )
        return 0

    return runner


def test_grid_covers_the_papers_tables():
    names = {c["name"] for c in cells.grid()}
    assert len(names) == len(cells.grid())  # no two cells share a file
    assert sum(c["part"] == "table1" for c in cells.grid()) == 24
    assert sum(c["part"] == "table2" for c in cells.grid()) == 6
    assert all(c["robots"] == 8 and c["failures"] for c in cells.grid() if c["part"] == "table2")
    # Table II's control: the same 8 robots without failures.
    control = [c for c in cells.grid() if c["part"] == "control"]
    assert len(control) == 3 and all(c["robots"] == 8 and not c["failures"] for c in control)
    # Every table cell trains the strong preset with 5 seeds; the paper-budget cells the paper's.
    tables = [c for c in cells.grid() if c["part"] != "paper_budget"]
    assert all(c["preset"] == "strong" and c["seeds"] == 5 for c in tables)
    budget = [c for c in cells.grid() if c["part"] == "paper_budget"]
    assert {(c["algo"], c["method"]) for c in budget} == {
        ("dqn", "ic"),
        ("ddqn", "ic"),
        ("dqn", "gsp"),
        ("ddqn", "gsp"),
    }
    assert all(c["preset"] == "paper" and c["ticks"] == 1_000_000 for c in budget)
    assert min(c["seeds"] for c in budget) >= 1


def test_finished_cells_are_skipped_and_half_written_ones_redone(tmp_path):
    root = str(tmp_path)
    c = cells.grid()[0]
    assert not records.is_done(c, root)
    calls = []
    record = running.run_cell(c, root, ticks=100, seeds=3, runner=fake_runner(calls))
    assert records.is_done(c, root) and record["success_rate"] == 0.5
    assert "--seeds" in calls[0]
    assert record["curve"] == [{"tick": 10, "wall_s": 2.0, "per_seed": [0.5] * 3}]
    # a torn write (the JSON cut short) is not "done"
    with open(records.cell_path(c, root), "w") as f:
        f.write('{"name": "x", "per_se')
    assert not records.is_done(c, root)
    # and running it again resumes the run folder instead of starting over
    running.run_cell(c, root, ticks=100, seeds=3, runner=fake_runner(calls))
    assert "--resume" in calls[1]
    assert "--resume" not in records.load_results(root)[c["name"]]["command"]
    assert records.is_done(c, root)
    # checkpoints every 2 minutes, fresh or resumed; not part of the command that makes the cell
    for argv in calls:
        assert argv[argv.index("--checkpoint-every") + 1] == str(running.CHECKPOINT_EVERY_S)
    assert "--checkpoint-every" not in records.load_results(root)[c["name"]]["command"]


def test_a_run_folder_of_other_settings_is_not_resumed_as_the_cell(tmp_path):
    root = str(tmp_path)
    c = {x["name"]: x for x in cells.grid()}["table1-td3-gsp-4-n4"]
    calls = []
    running.run_cell(c, root, ticks=100, seeds=3, runner=fake_runner(calls))
    os.remove(records.cell_path(c, root))  # the record moved aside to train the cell again
    out = os.path.join(root, c["name"])
    config_path = os.path.join(out, "config.json")
    saved = json.load(open(config_path))
    assert running.folder_changes(out, calls[0]) == {}
    # Since the run, the preset's route for TD3 changed and the plan took another seed.
    saved["config"]["env"]["progress_route"] = "shortest_path"
    saved["seeds"] = 2
    json.dump(saved, open(config_path, "w"))
    with pytest.raises(running.StaleRunFolder) as error:
        running.run_cell(c, root, ticks=100, seeds=3, runner=fake_runner(calls))
    assert len(calls) == 1  # nothing ran
    message = str(error.value)
    assert "env.progress_route shortest_path there, gate_opening today" in message
    assert "seeds 2 there, 3 today" in message and out in message
    # the grid's commands say so and exit 2, with no traceback
    for main, argv in (
        (cli.main, [c["name"], "--ticks", "100", "--seeds", "3"]),
        (strong.main, [c["name"]]),
    ):
        with pytest.raises(SystemExit) as exited:
            main(argv + ["--root", root])
        assert exited.value.code == 2
    assert len(calls) == 1
    # nor is a folder whose config cannot be read
    open(config_path, "w").write('{"config": {"env"')
    with pytest.raises(running.StaleRunFolder, match="cannot be read"):
        running.run_cell(c, root, ticks=100, seeds=3, runner=fake_runner(calls))
    # A field the run's config lacks counts as its default, as --resume reads it.
    del saved["config"]["env"]["progress_route"], saved["config"]["td3"]["gamma"]
    saved["seeds"] = 3
    json.dump(saved, open(config_path, "w"))
    assert running.folder_changes(out, calls[0]) == {
        "env.progress_route": ("straight", "gate_opening")
    }


def test_the_pace_compares_the_cells_run_with_their_estimates():
    first, second = cells.grid()[:2]
    results = {first["name"]: {"train_wall_s": 3 * cells.estimate_seconds(first)}}
    counted, ratio = records.pace(results, [first, second])
    assert counted == 1 and ratio == pytest.approx(3.0)
    assert records.pace({}, [first]) == (0, None)
    # A cell timed beside other work does not count.
    results[second["name"]] = {"train_wall_s": 1.0, "train_wall_note": "beside a lever run"}
    assert records.pace(results, [first, second]) == (1, pytest.approx(3.0))


def test_the_pace_line_counts_the_cells_left_and_says_nothing_of_none():
    first, second, third = cells.grid()[:3]
    results = {first["name"]: {"train_wall_s": 2 * cells.estimate_seconds(first)}}
    left_two = " ".join(report._pace_lines(results, [first, second, third]))
    assert "the other 2 cells need" in left_two
    assert left_two.startswith("Of those, the 1 timed with nothing else running took 2.0 times")
    left_one = " ".join(report._pace_lines(results, [first, second]))
    assert f"the other 1 cell needs {2 * cells.estimate_seconds(second) / 3600:.1f} h." in left_one
    results[second["name"]] = {"train_wall_s": 2 * cells.estimate_seconds(second)}
    none_left = " ".join(report._pace_lines(results, [first, second]))
    assert none_left.endswith("between days).") and "other" not in none_left


def test_the_list_gives_the_pace_and_the_hours_left_only_while_cells_are_left(tmp_path, capsys):
    first, second = cells.grid()[:2]
    record = {
        "name": first["name"],
        "per_seed": {"0": 0.5},
        "success_rate": 0.5,
        "train_wall_s": 2 * cells.estimate_seconds(first),
    }
    (tmp_path / f"{first['name']}.json").write_text(json.dumps(record))
    cli.main(["--list", first["name"], second["name"], "--root", str(tmp_path)])
    out = capsys.readouterr().out
    assert "took 2.0x their estimates: at that pace" in out
    assert "h for the 1 left" in out
    cli.main(["--list", first["name"], "--root", str(tmp_path)])
    out = capsys.readouterr().out
    assert out.startswith("0 of 1 cells to run")
    assert "took 2.0x their estimates\n" in out and "at that pace" not in out


def test_a_cell_that_chose_its_policies_records_which_and_the_last_iterates(tmp_path):
    chosen = {
        "policy": "chosen on the selection layouts",
        "chosen_tick": {"0": 4, "1": 10, "2": 10},
        "selection_score": {"0": 0.9, "1": 0.8, "2": 0.7},
        "per_seed_last_iterate": {"0": 0.2, "1": 0.5, "2": 0.5},
    }
    c = cells.grid()[0]
    record = running.run_cell(c, str(tmp_path), ticks=10, seeds=3, runner=fake_runner([], **chosen))
    assert {k: record[k] for k in chosen} == chosen
    plain = running.run_cell(c, str(tmp_path / "plain"), ticks=10, seeds=3, runner=fake_runner([]))
    assert not set(chosen) & set(plain)


def test_results_document_from_fixture_json(tmp_path):
    root = str(tmp_path)
    by_name = {c["name"]: c for c in cells.grid()}
    ic = by_name["table1-td3-ic-2-n4"]
    gsp = by_name["table1-td3-gsp-2-n4"]
    running.run_cell(ic, root, ticks=10, seeds=3, runner=fake_runner([], rate=0.5))
    running.run_cell(gsp, root, ticks=10, seeds=3, runner=fake_runner([], rate=0.9))
    text = report.render_results(records.load_results(root))
    assert "50 [40, 60] / 91" in text  # ours with its interval, then the paper's
    assert "90 [80, 100] / 97" in text
    # equal seeds within a cell: no spread, so any difference separates
    assert "| GSP beats IC | TD3, obstacles 2: GSP vs IC | beats (+40.0) | not run there |" in text
    assert "not run" in text  # cells without results say so
    assert "table1-td3-gsp-2-n4 | 3 | 12 |" in text
    assert f"for all {len(cells.grid())} cells" in text and "2 of them have been run" in text


def test_each_cell_trains_its_own_ticks_seeds_and_preset(tmp_path):
    c4 = cells.cell("table1", "td3", "ic", "2")
    assert cells.estimate_seconds(c4, 1000, 3) > cells.estimate_seconds(c4, 1000, 1)
    assert cells.estimate_seconds(c4) > cells.estimate_seconds(c4, 1000)
    paper_dqn = {c["name"]: c for c in cells.grid()}["paper_budget-dqn-gsp-2-n4"]
    calls = []
    running.run_cell(paper_dqn, str(tmp_path), runner=fake_runner(calls))
    argv = calls[0]
    assert argv[argv.index("--steps") + 1] == "1000000" and argv[argv.index("--seeds") + 1] == "1"
    assert argv[argv.index("--preset") + 1] == "paper"
    c8 = cells.table2_cell("ic", "2")
    running.run_cell(c8, str(tmp_path / "scratch"), ticks=100, seeds=3, runner=fake_runner(calls))
    assert calls[1][calls[1].index("--steps") + 1] == str(100 * cells.TABLE2_BUDGET)
    assert calls[1][calls[1].index("--preset") + 1] == "strong"


def test_a_long_cell_is_scored_no_more_often_than_a_grid_length_one():
    def settings(c):
        argv = running.cell_argv(c, c["ticks"], c["seeds"], "out")
        pairs = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
        return dict(p.split("=") for p in pairs)

    by_name = {c["name"]: c for c in cells.grid()}
    cylinders, gate = by_name["table1-dqn-ic-2-n4"], by_name["table1-dqn-ic-gate-n4"]
    assert 2 * gate["ticks"] == 3 * cylinders["ticks"]
    # Every 3 chunks at 60 000 ticks (the preset's own select_every, so not on the command):
    # ten scorings; every 6 at 90 000, not 3, which would score it 15 times.
    assert settings(cylinders) == {"eval_every": "3"}
    assert settings(gate) == {"eval_every": "6", "select_every": "6"}
    assert settings(by_name["table1-td3-ic-gate-n4"]) == {
        "eval_every": "3",
        "select_every": "1",
        "gate_every": "17",
    }
    # 1 000 000 ticks are 16.7 times 60 000: every 51 chunks, 9 scorings and the last.
    assert settings(by_name["paper_budget-dqn-ic-2-n4"]) == {"eval_every": "51"}
    for name in ("table2-td3-gsp-4-n8-fail", "control-td3-gk-2-n8"):
        expected = {"eval_every": "3", "select_every": "1", "select_from": "10000"}
        assert settings(by_name[name]) == expected
    # The estimate charges the longer run's extra ticks for training, and no more scorings.
    assert cells.scored_episodes(gate) < cells.scored_episodes(cylinders)
    extra = cells.SECONDS_PER_TICK[("strong", "dqn", "ic")] * (gate["ticks"] - 60_000) * 5
    short, long = cells.estimate_seconds(cylinders), cells.estimate_seconds(gate)
    assert extra - 60 < long - short < extra


def test_ddqn_is_estimated_at_its_own_rate_where_it_has_one():
    """The strong preset's DDQN cells take DDQN's rows, the same cells' scorings as DQN's; a
    preset and method without a DDQN row take the DQN family's."""
    by_name = {c["name"]: c for c in cells.grid()}
    for method in ("ic", "gsp"):
        dqn, ddqn = by_name[f"table1-dqn-{method}-2-n4"], by_name[f"table1-ddqn-{method}-2-n4"]
        rates = [cells.SECONDS_PER_TICK[("strong", a, method)] for a in ("ddqn", "dqn")]
        extra = (rates[0] - rates[1]) * dqn["ticks"] * 5
        assert extra > 0
        gap = cells.estimate_seconds(ddqn) - cells.estimate_seconds(dqn)
        assert gap == pytest.approx(extra)
    assert ("paper", "ddqn", "gsp") not in cells.SECONDS_PER_TICK
    paper_gsp = [by_name[f"paper_budget-{a}-gsp-2-n4"] for a in ("dqn", "ddqn")]
    assert cells.estimate_seconds(paper_gsp[1]) == cells.estimate_seconds(paper_gsp[0])


def test_the_estimate_counts_the_episodes_each_scoring_plays():
    from jaxswarm.config import TrainConfig, strong_config

    assert cells.CHUNK_TICKS == TrainConfig().chunk_ticks
    assert cells.SELECT_LAYOUTS == strong_config().select_layouts
    by_name = {c["name"]: c for c in cells.grid()}
    # TD3, 20k ticks: 10 chunks, selected after each, tested after the 3rd, 6th, 9th and 10th;
    # then the test, 1000-layout and last-iterate scores.
    td3 = by_name["table1-td3-ic-2-n4"]
    assert cells.scored_episodes(td3) == 10 * 200 + 4 * 100 + 100 + 1000 + 100
    # DQN, 60k ticks: 30 chunks, selected and tested every 3rd.
    assert cells.scored_episodes(by_name["table1-dqn-ic-2-n4"]) == 10 * 200 + 10 * 100 + 1200
    # The paper preset selects nothing: 500 chunks tested every 51st and after the last.
    assert cells.scored_episodes(by_name["paper_budget-dqn-ic-2-n4"]) == 10 * 100 + 1100
    # Eight robots score the selection layouts from tick 10 000 on (the 5th chunk to the 10th),
    # each episode at a higher price.
    for name in ("table2-td3-ic-2-n8-fail", "control-td3-ic-2-n8"):
        assert cells.scored_episodes(by_name[name]) == 6 * 200 + 4 * 100 + 100 + 1000 + 100
        assert cells.estimate_seconds(by_name[name]) > cells.estimate_seconds(td3)


def test_the_whole_grid_fits_its_budget():
    hours = sum(cells.estimate_seconds(c) for c in cells.grid()) / 3600
    assert cells.GRID_BUDGET_HOURS == 12.0
    assert hours <= cells.GRID_BUDGET_HOURS, f"the grid is estimated at {hours:.1f} h, over 12 h"


def test_cells_are_selected_by_part_or_pattern_in_the_order_given():
    every = cells.grid()
    chosen = cells.select(every, ["gk-*-2-*", "gk", "table1-td3-*-gate-*"])
    names = [c["name"] for c in chosen]
    assert names[0] == "gk-td3-gk-2-n4"  # the pattern first, then the rest of its part
    assert sorted(names[1:3]) == ["gk-td3-gk-4-n4", "gk-td3-gk-gate-n4"]
    assert names[3:] == ["table1-td3-ic-gate-n4", "table1-td3-gsp-gate-n4"]
    assert len(set(names)) == len(names)
    with pytest.raises(ValueError, match="names no part"):
        cells.select(every, ["table3"])


def test_training_time_adds_up_over_resumed_sessions():
    rows = [{"wall_s": 10.0}, {"wall_s": 20.0}, {"wall_s": 5.0}, {"wall_s": 9.0}]
    assert running.training_wall_s(rows, 12.0) == 32.0  # 20 s, then a resumed session of 12 s
    assert running.training_wall_s(rows[:2], 21.0) == 21.0
    # resumed after the last chunk: the last session only evaluated, and wrote no row
    assert running.training_wall_s(rows[:2], 3.0) == 23.0


def test_report_and_figures_never_train(tmp_path, monkeypatch):
    def no_training(*args, **kwargs):
        raise AssertionError("a report must not train")

    monkeypatch.setattr(cli, "run_cell", no_training)
    monkeypatch.setattr(report, "RESULTS_MD", str(tmp_path / "RESULTS.md"))
    analysed = []
    monkeypatch.setattr(
        "benchmarks.paper.analyses.make_figures",
        lambda results, root, *paths: analysed.append(root),
    )
    cli.main(["--report", "--root", str(tmp_path)])
    cli.main(["--figures", "--root", str(tmp_path)])
    assert analysed == [str(tmp_path)] and (tmp_path / "RESULTS.md").exists()
    with pytest.raises(SystemExit):
        cli.main(["--figures", "table1", "--root", str(tmp_path)])


def test_every_report_redraws_the_learning_curves_of_the_cells_run(tmp_path, monkeypatch):
    # A scratch root gets its own RESULTS.md and figures/; the docs' stay untouched.
    root, docs = tmp_path / "paper", tmp_path / "docs"
    monkeypatch.setattr(report, "RESULTS_MD", str(docs / "RESULTS.md"))
    by_name = {c["name"]: c for c in cells.grid()}

    def run_and_report(name):
        running.run_cell(by_name[name], str(root), ticks=10, seeds=3, runner=fake_runner([]))
        cli.main(["--report", "--root", str(root)])
        assert not docs.exists()
        return sorted(os.listdir(root / "figures")), (root / "RESULTS.md").read_text()

    drawn, text = run_and_report("table2-td3-gk-2-n8-fail")
    assert drawn == ["curves_table2.png"]  # nothing for the cells not run
    assert "(figures/curves_table2.png)" in text and "(figures/curves_table1_2.png)" not in text
    drawn, text = run_and_report("table1-td3-ic-2-n4")
    assert "curves_table1_2.png" in drawn and "(figures/curves_table1_2.png)" in text
    # The reward comparison is the earlier grid's: never drawn from a scratch grid's cells.
    assert "curves_reward.png" not in drawn


def test_the_earlier_grid_keeps_why_table2_trained_longer(tmp_path):
    short = str(tmp_path / "short")
    running.run_cell(
        cells.table2_cell("ic", "2"), short, ticks=10, seeds=3, runner=fake_runner([], rate=0.1)
    )
    text = report.render_results({}, short_budget=records.load_results(short))
    earlier = text[text.index("## The earlier grid") :]
    assert "At 10 ticks, table2-td3-ic-2-n8-fail reached 10 [0, 20] (seeds 10, 10, 10%" in earlier
    assert "## The earlier grid" not in report.render_results({})


def test_claims_compare_every_pair_of_the_papers_order_in_table2(tmp_path):
    root = str(tmp_path)
    for method, rate in (("ic", 0.1), ("gk", 0.5), ("gsp", 0.55)):
        running.run_cell(
            cells.table2_cell(method, "2"), root, ticks=10, seeds=3, runner=fake_runner([], rate)
        )
    text = report.render_results(records.load_results(root))
    assert (
        "| GSP matches or beats GK | TD3, 8 robots with failures, obstacles 2: GSP vs GK |" in text
    )
    assert (
        "- TD3, 8 robots with failures, obstacles 2: GK beats IC (50 [40, 60] vs 10 [0, 20])"
        in text
    )
    assert "Baseline, the scripted controller, 8 robots, same failures: obstacles 2: 88%" in text


def test_a_pair_trained_with_other_settings_is_shown_but_not_counted():
    def record(method, route, lr):
        config = {"algo": "td3", "method": method, "env": {"progress_route": route}}
        config |= {"td3": {"lr": 1e-3}, "dqn": {"lr": lr}}  # DQN's fields do not train TD3
        return {"per_seed": {"0": 0.5, "1": 0.6, "2": 0.7}, "config": {"config": config}}

    gk, gsp = (cells.gk_comparison_cell(m, "gate")["name"] for m in ("gk", "gsp"))
    same = claims.claim_rows(
        {gk: record("gk", "straight", 3e-4), gsp: record("gsp", "straight", 1e-3)}
    )
    assert same[0]["settings_differ"] == [] and claims.compared(same) == same
    assert claims.left_out_sentence(same) == ""
    differing = {gk: record("gk", "straight", 1e-3), gsp: record("gsp", "shortest_path", 1e-3)}
    other = claims.claim_rows(differing)
    assert other[0]["settings_differ"] == ["env.progress_route"]
    assert claims.compared(other) == []
    assert "1 pair left out" in claims.left_out_sentence(other)
    section = "\n".join(claims.claims_section(differing))
    assert "| trained with other env.progress_route |" in section
    assert "- Not counted below: 1 pair left out" in section
    assert "GSP matches or beats GK: holds in" not in section  # no pair left to count


def test_a_pair_not_separable_says_what_more_seeds_would_separate():
    def record(per_seed):
        return {"per_seed": {str(i): v for i, v in enumerate(per_seed)}}

    a, b = record([0.80, 0.90, 0.70, 0.85, 0.75]), record([0.78, 0.88, 0.68, 0.83, 0.73])
    s = claims.separation(a, b)
    # sd 0.079 each: 5 seeds separate 2.776 * 0.158 / sqrt(5) = 19.6 points, not the 2 observed
    assert s["relation"] == "is not separable from" and abs(s["difference"] - 2.0) < 1e-9
    assert abs(s["smallest_separable"] - 19.6) < 0.1
    # the seeds needed: the first n with t(n - 1) * 0.158 / sqrt(n) below 0.02 (about 250: more
    # than the count goes to)
    assert s["seeds_needed"] is None
    wide = claims.separation(record([0.9, 0.92, 0.88]), record([0.5, 0.52, 0.48]))
    assert wide["relation"] == "beats" and wide["seeds"] == 3
    # against a fixed number (the scripted controller) only one side has a spread
    s = claims.separation(a, 0.70)
    assert s["relation"] == "beats" and s["difference"] > 9.9
    # t(11) 0.158 / sqrt(12) = 0.1004 does not separate 0.10; t(12) 0.158 / sqrt(13) = 0.0955 does
    assert claims.seeds_to_separate(0.10, 0.158) == 13
    assert claims.separation(a, b, "_1000") is None  # not evaluated there


def test_curve_summary_separates_a_rising_cell_from_a_swinging_one():
    def record(algo, points, part="table1"):
        curve = [
            {"tick": 6000 * (i + 1), "wall_s": None, "per_seed": p} for i, p in enumerate(points)
        ]
        return {"algo": algo, "part": part, "curve": curve}

    rising = record("td3", [[0.0, 0.0], [0.1, 0.2], [0.2, 0.4], [0.5, 0.7]])
    swinging = record("dqn", [[0.2, 0.2], [0.9, 0.8], [0.5, 0.5], [0.6, 0.4]])
    longer = record("td3", [[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.1, 0.1]], part="table2")
    text = "\n".join(report._curve_lines({"a": rising, "b": swinging, "c": longer}))
    # Table II's longer 8-robot cells are summed apart from the 4-robot TD3 cells.
    assert "TD3 in Table II (8 robots with failures) (1 cell(s)): the last third" in text
    assert "success by -10 points" in text
    # TD3: final minus the point at 2/3 of 24 000 ticks (16 000 -> the 18 000 point): +30 points.
    assert "TD3 (1 cell(s)): the last third of training moved a seed's success by +30" in text
    assert "TD3" in text and "0 points below the best point" in text
    # DQN: final - point at 18 000 = (0.1 - 0.1) / 2 = 0; best - final = (0.3 + 0.4) / 2 = 35.
    assert "DQN (1 cell(s)): the last third of training moved a seed's success by +0" in text
    assert "35 points below the best point" in text
    assert report._curve_lines({}) == []


def test_every_table_cell_shows_its_history(tmp_path):
    old, earlier, new = (str(tmp_path / d) for d in ("old", "earlier", "new"))
    c = {x["name"]: x for x in cells.grid()}["table1-td3-ic-2-n4"]
    running.run_cell(c, old, ticks=10, seeds=3, runner=fake_runner([], rate=0.5))
    json.dump({"probe_impact": {}}, open(os.path.join(old, "paper_analysis.json"), "w"))
    superseded = records.load_results(old)  # the analysis summary beside the cells is no cell
    assert list(superseded) == ["table1-td3-ic-2-n4"]
    text = report.render_results({}, superseded=superseded)
    assert "| table1-td3-ic-2-n4 | 50 [40, 60] | not run | not run |" in text
    running.run_cell(c, earlier, ticks=10, seeds=3, runner=fake_runner([], rate=0.7))
    running.run_cell(c, new, ticks=10, seeds=3, runner=fake_runner([], rate=0.9))
    text = report.render_results(
        records.load_results(new), superseded=superseded, earlier=records.load_results(earlier)
    )
    assert "| table1-td3-ic-2-n4 | 50 [40, 60] | 70 [60, 80] | 90 [80, 100] |" in text
    assert "over the grid's history" not in report.render_results({})
    annealed_root = str(tmp_path / "annealed")
    running.run_cell(c, annealed_root, ticks=10, seeds=3, runner=fake_runner([], rate=0.3))

    def with_history(*roots):  # the kept stages' folders, oldest first
        history = [
            (stage, records.load_results(root))
            for stage, root in zip(records.STRONG_HISTORY, roots, strict=False)
        ]
        return report.render_results(
            records.load_results(new),
            superseded=superseded,
            earlier=records.load_results(earlier),
            history=history,
        )

    text = with_history(annealed_root)
    row = "| table1-td3-ic-2-n4 | 50 [40, 60] | 70 [60, 80] | 30 [20, 40] | 90 [80, 100] |"
    assert row in text and "TD3 annealed" in text and "Last iterate" not in text
    # every kept stage has its column, oldest first
    last_root = str(tmp_path / "last_iterate")
    running.run_cell(c, last_root, ticks=10, seeds=3, runner=fake_runner([], rate=0.6))
    text = with_history(annealed_root, last_root)
    row = (
        "| table1-td3-ic-2-n4 | 50 [40, 60] | 70 [60, 80] | 30 [20, 40] | 60 [50, 70] "
        "| 90 [80, 100] |"
    )
    assert row in text and "strong, last iterate (5 seeds) | now |" in text


def test_td3_ablation_stands_between_td3_and_ddpg(tmp_path):
    root = str(tmp_path)
    by_name = {c["name"]: c for c in cells.grid()}
    ablations = [c for c in cells.earlier_grid() if c["part"] == "ablation"]
    assert [c["extra"] for c in ablations] == list(cells.TD3_ABLATIONS.values())
    running.run_cell(
        by_name["table1-td3-ic-4-n4"], root, ticks=10, seeds=3, runner=fake_runner([], rate=0.3)
    )
    running.run_cell(
        by_name["table1-ddpg-ic-4-n4"], root, ticks=10, seeds=3, runner=fake_runner([], rate=0.8)
    )
    drawn = tmp_path / "figures"
    figures.make_record_figures(records.load_results(root), str(drawn))
    assert "curves_ablation.png" not in os.listdir(drawn)  # drawn once an ablation is run
    running.run_cell(ablations[0], root, ticks=10, seeds=3, runner=fake_runner([], rate=0.8))
    figures.make_record_figures(records.load_results(root), str(drawn))
    assert "curves_ablation.png" in os.listdir(drawn)
    calls = []
    running.run_cell(ablations[1], root, ticks=10, seeds=3, runner=fake_runner(calls, rate=0.35))
    assert "td3.twin_critics=False" in calls[0]
    text = report.render_results({}, earlier=records.load_results(root))
    assert "| TD3 (twin critics, policy delay 2, target smoothing) | 30 [20, 40] |" in text
    assert "| DDPG (none of the three) | 80 [70, 90] |" in text
    assert "| TD3, no target smoothing | not run |" in text
    assert "- Policy delay 1 beats TD3 (80 [70, 90] vs" in text
    assert (
        "- One critic is not separable from TD3 (35 [25, 45] vs 30 [20, 40]); it loses to DDPG"
        in text
    )
    assert "- TD3 loses to DDPG (30 [20, 40] vs 80 [70, 90])." in text


def test_the_part_beyond_the_paper_quotes_its_records():
    from benchmarks.paper.beyond import beyond_section, ctce_lines, sim_to_sim_lines

    assert beyond_section({}, {}, {}) == []
    ctce = {
        "ctce-brax-ppo-4-n4": {
            "obstacles": "4", "robots": 4, "per_seed": {"0": 0.81, "1": 0.7, "2": 0.9},
            "success_rate": 0.8033, "ci95": [0.55, 1.0], "success_rate_1000": 0.795,
            "ci95_1000": [0.6, 0.99], "scripted_success_rate": 0.76, "train_wall_s": 330.0,
            "command": "python -m jaxswarm.run --algo brax-ppo --obstacles 4",
        }
    }  # fmt: skip
    grid = {"table1-dqn-ic-4-n4": {"success_rate": 0.82, "ci95": [0.8, 0.84]}}
    text = "\n".join(ctce_lines(ctce, grid))
    assert "81 / 70 / 90%" in text and "80 [55, 100]" in text and "79.5 [60.0, 99.0]" in text
    assert "82 [80, 84]" in text and "not run" in text  # DQN-GSP on 4 cylinders is missing
    assert "| 76% | 5.5 |" in text and "--algo brax-ppo --obstacles 4" in text
    s2s = {
        "table1-ddqn-ic-4-n4": {
            "algo": "ddqn", "method": "ic", "obstacles": "4", "planar_per_seed": {"0": 0.8},
            "planar_success_rate": 0.8, "planar_scripted_success_rate": 0.76,
            "mjx_per_seed": {"0": 0.6}, "mjx_success_rate": 0.6, "mjx_ci95": [0.6, 0.6],
            "mjx_scripted_success_rate": 0.7, "mjx_settings": {"substeps": 10},
            "command": "python -m jaxswarm.eval x --physics mjx",
        }
    }  # fmt: skip
    text = "\n".join(sim_to_sim_lines(s2s))
    assert "| DDQN-IC | 4 cylinders | 80% | 80% | 60% | 60 [60, 60] | 76% | 70% |" in text
    assert "substeps 10" in text and "earlier policies" not in text
    # Once the grid trains the cell again, its row says the policies are the earlier ones.
    same = {"table1-ddqn-ic-4-n4": {"per_seed": {"0": 0.8}}}
    assert "earlier policies" not in "\n".join(sim_to_sim_lines(s2s, same))
    retrained = {"table1-ddqn-ic-4-n4": {"per_seed": {"0": 0.9}}}
    text = "\n".join(sim_to_sim_lines(s2s, retrained))
    assert (
        "| DDQN-IC (earlier policies) | 4 cylinders |" in text and "sim_to_sim_superseded" in text
    )
    section = "\n".join(beyond_section(grid, ctce, s2s))
    assert "## Beyond the paper" in section and "81 / 70 / 90%" in section


def test_cells_timed_beside_other_work_share_a_numbered_note_in_the_results():
    with open(os.path.join(records.ROOT, "table1-dqn-ic-4-n4.json")) as f:
        quiet = {k: v for k, v in json.load(f).items() if k != "train_wall_note"}
    busy = dict(quiet, train_wall_note="trained beside a lever run")
    results = {"a": quiet, "b": busy, "c": dict(quiet, train_wall_note="beside the CI"), "d": busy}
    lines = report._cells_section(results)
    seconds = f"{quiet['train_wall_s']:.0f}"
    walls = [line.split(" | ")[2] for line in lines if line[2:4] in ("a ", "b ", "c ", "d ")]
    assert walls == [seconds, f"{seconds} (1)", f"{seconds} (2)", f"{seconds} (1)"]
    assert lines[-3:] == ["(1) trained beside a lever run.", "", "(2) beside the CI."]


def test_a_short_gate_cell_paces_its_curriculum_to_reach_the_test_opening():
    def curriculum(name):
        c = next(c for c in cells.grid() if c["name"] == name)
        argv = running.cell_argv(c, c["ticks"], c["seeds"], "out")
        sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
        return [s for s in sets if s.startswith("gate_every=")]

    # 20 000 ticks: a shrink every 17 episodes, a third of the 60 000-tick preset's 50.
    assert curriculum("table1-td3-ic-gate-n4") == ["gate_every=17"]
    assert curriculum("gk-td3-gk-gate-n4") == ["gate_every=17"]
    # DQN's 120 000 ticks keep the preset's pace; without a gate there is no curriculum.
    assert curriculum("table1-dqn-ic-gate-n4") == []
    assert curriculum("table1-td3-ic-2-n4") == []
    assert cells.gate_every(30_000) == 25 and cells.gate_every(1) == 1


def test_a_cell_the_grid_now_trains_for_other_ticks_is_named_with_them():
    record = {"name": "table1-dqn-ic-gate-n4", "algo": "dqn", "preset": "strong"}
    record["ticks"] = 120_000
    assert records.ticks_changes(record) == {"ticks": (120_000, cells.GATE_TICKS["dqn"])}
    line = report._stale_lines({record["name"]: record})[0]
    assert "table1-dqn-ic-gate-n4 (120000 ticks where the grid now has 90000)" in line
    record["ticks"] = cells.GATE_TICKS["dqn"]
    assert records.ticks_changes(record) == {}
    assert report._stale_lines({record["name"]: record}) == []


def test_a_cell_whose_preset_changed_its_learner_since_is_named_with_the_change():
    import dataclasses

    from jaxswarm.config import strong_config

    trained = json.loads(json.dumps(dataclasses.asdict(strong_config(algo="dqn"))))
    record = {"name": "table1-dqn-ic-2-n4", "algo": "dqn", "preset": "strong"}
    record["config"] = {"config": trained}
    assert records.learner_changes(record) == {}
    trained["dqn"]["lr"] = 1.234e-4
    trained["dqn"]["a_field_the_preset_no_longer_has"] = 1
    assert records.learner_changes(record) == {"lr": (1.234e-4, strong_config().dqn.lr)}
    line = report._stale_lines({record["name"]: record})[0]
    assert (
        line.startswith("1 cell trained") and "table1-dqn-ic-2-n4 (dqn.lr 0.0001234 where" in line
    )
    assert records.learner_changes(dict(record, preset="paper")) != {}  # paper's lr is 1e-4
    # A cell trained before a field existed trained as its default does: TD3 cells from before
    # the actor hinge lack its fields, and the strong preset now sets them.
    td3 = json.loads(json.dumps(dataclasses.asdict(strong_config(algo="td3"))))
    del td3["td3"]["actor_preactivation_penalty"], td3["td3"]["actor_preactivation_margin"]
    old_td3 = {"name": "table1-td3-ic-2-n4", "algo": "td3", "preset": "strong"}
    old_td3["config"] = {"config": td3}
    assert records.learner_changes(old_td3) == {
        "actor_preactivation_penalty": (0.0, 1e-3),
        "actor_preactivation_margin": (0.0, 3.0),
    }
    assert report._stale_lines({}) == []


def test_a_stale_cells_command_trains_what_the_cell_trained_not_todays_preset():
    import dataclasses
    import shlex

    from jaxswarm import run
    from jaxswarm.config import strong_config

    config = strong_config(algo="td3", method="ic", obstacles="2", num_robots=4)
    trained = json.loads(json.dumps(dataclasses.asdict(config)))
    del trained["td3"]["actor_preactivation_penalty"], trained["td3"]["actor_preactivation_margin"]
    trained["td3"]["hidden"] = [64, 32]  # a tuple field, to check its spelling on the command
    record = dict(
        name="table1-td3-ic-2-n4", part="table1", algo="td3", method="ic", obstacles="2",
        robots=4, failures=False, extra={}, preset="strong",
        config={"config": trained, "seeds": 5},
    )  # fmt: skip
    command = running.from_scratch_command(record)
    assert "--set td3.actor_preactivation_penalty=0.0" in command
    args = run.build_parser().parse_args(shlex.split(command)[3:])
    rebuilt = json.loads(json.dumps(dataclasses.asdict(run.make_config(args).learner)))
    assert rebuilt == dict(
        trained["td3"], actor_preactivation_penalty=0.0, actor_preactivation_margin=0.0
    )
    # A cell trained as the preset trains today gets no such --set.
    record["config"]["config"] = json.loads(json.dumps(dataclasses.asdict(config)))
    assert "--set td3." not in running.from_scratch_command(record)


def test_a_records_command_sets_back_the_environment_its_preset_has_changed_since():
    import dataclasses
    import shlex

    from jaxswarm import run
    from jaxswarm.config import strong_config

    config = strong_config(algo="ddpg", method="gsp", obstacles="4", num_robots=4)
    trained = json.loads(json.dumps(dataclasses.asdict(config)))
    trained["env"].update(progress_route="gate_opening", observed_proximity="sensor")
    del trained["env"]["push_credit"]  # a field added since: the record trained with its default
    record = dict(
        name="table1-ddpg-gsp-4-n4", part="table1", algo="ddpg", method="gsp", obstacles="4",
        robots=4, failures=False, extra={}, preset="strong",
        config={"config": trained, "seeds": 5},
    )  # fmt: skip
    assert running.env_changes(record) == {
        "progress_route": ("gate_opening", "shortest_path"),
        "observed_proximity": ("sensor", "linear"),
    }
    command = running.from_scratch_command(record)
    assert "--set env.progress_route=gate_opening --set env.observed_proximity=sensor" in command
    rebuilt = run.make_config(run.build_parser().parse_args(shlex.split(command)[3:])).env
    assert json.loads(json.dumps(dataclasses.asdict(rebuilt))) == dict(
        trained["env"], push_credit=config.env.push_credit
    )
    # Trained as the preset trains today: no --set env.
    record["config"]["config"] = json.loads(json.dumps(dataclasses.asdict(config)))
    assert running.env_changes(record) == {}
    assert "--set env." not in running.from_scratch_command(record)


def test_a_gsp_cells_command_sets_back_the_gsp_settings_its_preset_has_changed_since():
    import dataclasses
    import shlex

    from jaxswarm import run
    from jaxswarm.config import strong_config

    config = strong_config(algo="dqn", method="gsp", obstacles="gate", num_robots=4)
    trained = json.loads(json.dumps(dataclasses.asdict(config)))
    trained["gsp"]["batch_size"] = 256
    record = dict(
        name="table1-dqn-gsp-gate-n4", part="table1", algo="dqn", method="gsp",
        obstacles="gate", robots=4, failures=False, extra={}, preset="strong",
        config={"config": trained, "seeds": 5},
    )  # fmt: skip
    assert records.gsp_changes(record) == {"batch_size": (256, 100)}
    assert (
        "gsp.batch_size 256 where the preset now has 100"
        in report._stale_lines({record["name"]: record})[0]
    )
    command = running.from_scratch_command(record)
    assert "--set gsp.batch_size=256" in command
    rebuilt = run.make_config(run.build_parser().parse_args(shlex.split(command)[3:])).gsp
    assert json.loads(json.dumps(dataclasses.asdict(rebuilt))) == trained["gsp"]
    # An IC cell trains no GSP network: its GSP settings are no change to name.
    ic = dict(record, name="table1-dqn-ic-gate-n4", method="ic")
    assert records.gsp_changes(ic) == {} and "--set gsp." not in running.from_scratch_command(ic)
    record["config"]["config"] = json.loads(json.dumps(dataclasses.asdict(config)))
    assert records.gsp_changes(record) == {}
    assert "--set gsp." not in running.from_scratch_command(record)


def test_a_records_command_scores_as_often_as_it_trained_not_as_the_plan_does_now():
    import dataclasses

    from jaxswarm.config import strong_config

    c = cells.table2_cell("ic", "2")
    planned = running.cell_argv(c, c["ticks"], c["seeds"], "out")
    assert "select_from=10000" in planned
    config = strong_config(algo="td3", method="ic", obstacles="2", num_robots=8)
    trained = json.loads(json.dumps(dataclasses.asdict(config)))
    trained.update(total_ticks=c["ticks"], select_every=2, eval_every=3)
    del trained["select_from"]  # a record from before the field: it trained with its default
    record = dict(
        {k: c[k] for k in ("name", "part", "algo", "method", "obstacles", "robots", "failures")},
        extra={}, preset="strong", config={"config": trained, "seeds": 5},
    )  # fmt: skip
    command = running.from_scratch_command(record)
    assert "--set select_every=2" in command and "select_from" not in command
    trained.update(select_every=1, select_from=10000)  # trained as the plan says now
    command = running.from_scratch_command(record)
    assert "--set select_every=1 --set select_from=10000" in command
