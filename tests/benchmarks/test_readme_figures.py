"""The figures README.md and benchmarks/README.md quote agree with the committed result files.

Their generated blocks are rewritten by `python -m benchmarks.paper --report`; these tests
regenerate them from benchmarks/results/ and fail when a result file changed without the text.
No training runs here.
"""

import glob
import json
import os
import re
from pathlib import Path

import pytest

from benchmarks import readme_figures
from benchmarks.paper import beyond, cells, records, report
from jaxswarm import run

REPO = Path(__file__).resolve().parents[2]
# "93, 99 and 87%", "47-71%", "45 against 6%", "76 / 66 / 57%": every number of a percentage.
# "92.4%" (one decimal) is a figure of its own.
NUMBER = r"\d+(?:\.\d)?"
PERCENT_RUN = re.compile(rf"{NUMBER}(?:(?:, | and | against | to |-| / ){NUMBER})*%")


@pytest.fixture(autouse=True)
def in_repository(monkeypatch):
    monkeypatch.chdir(REPO)  # the result paths are relative to the repository root


def generated():
    return readme_figures.current_blocks()


def percentages(text):
    """The numbers of every percentage in a text but "95% interval", a kind, not a figure."""
    text = re.sub(r"95% interval", "", text)
    return [float(n) for run in PERCENT_RUN.findall(text) for n in re.findall(NUMBER, run)]


def rates_in(value):
    """Every rate in [0, 1] held anywhere in a result record, as a whole percentage and as one
    with a decimal."""
    if isinstance(value, dict):
        return {p for v in value.values() for p in rates_in(v)}
    if isinstance(value, list):
        return {p for v in value for p in rates_in(v)}
    if isinstance(value, float | int) and not isinstance(value, bool) and 0 <= value <= 1:
        return {round(100 * value), round(100 * value, 1)}
    return set()


# Which fields of the result files each block quotes: a percentage in it must be one of theirs.
SUMMARY = ("success_rate", "scripted_success_rate")
BLOCK_FIELDS = {
    "default-run": SUMMARY + ("success_rate_1000", "scripted_success_rate_1000"),
    "why-default": SUMMARY + ("per_seed", "success_rate_1000"),
    "grid-cost": (),
    "grid-summary": SUMMARY,
    "grid-claims": SUMMARY,
    "scripted": SUMMARY,
    "three-seeds": ("per_seed", "curve"),
    "gsp-forms": ("success_rate", "success_per_seed"),
    "levers": (
        "success_rate",
        "per_seed",
        "success_rate_1000",
        "per_seed_1000",
        "scripted_success_rate_1000",
        # validation.json's fields
        "scripted_success_rate",
        "success_rate_last_iterate",
        "per_seed_last_iterate",
        "solved_by_some_seed",
        "solved_by_every_seed",
        "per_seed_epsilon",
    ),  # fmt: skip
    "strong": SUMMARY
    + ("per_seed", "success_rate_1000", "per_seed_1000", "scripted_success_rate_1000", "paper"),
    "ctce": SUMMARY + ("per_seed", "success_rate_1000", "ci95_1000"),
    "sim-to-sim": (
        "planar_per_seed",
        "planar_success_rate",
        "planar_scripted_success_rate",
        "mjx_per_seed",
        "mjx_success_rate",
        "mjx_ci95",
        "mjx_scripted_success_rate",
    ),  # fmt: skip
}


def recorded_percentages(fields):
    """Whole percentages of the given fields of every result file (cells and CLI runs)."""
    paths = glob.glob("benchmarks/results/paper*/*.json")
    paths += glob.glob(f"{readme_figures.LEVERS}/*/eval.json")
    paths += glob.glob(f"{readme_figures.LEVERS}/*/validation.json")
    paths += glob.glob(f"{readme_figures.STRONG}/*.json")
    paths += glob.glob(f"{beyond.CTCE_ROOT}/*.json") + glob.glob(f"{beyond.SIM_TO_SIM_ROOT}/*.json")
    paths += [
        f"{readme_figures.DEFAULT_RUN}/eval.json",
        f"{readme_figures.SCRIPTED_NO_OBSTACLES}/eval.json",
    ]
    documents = []
    for path in paths:
        with open(path) as f:
            documents.append(json.load(f))
    gsp_forms = readme_figures.load_gsp_forms()
    documents += list(gsp_forms["forms"].values()) if gsp_forms else []
    # The paper's own Table I, which the strong cells are set against.
    documents.append({"success_rate": 0.0, "paper": [v / 100 for v in cells.PAPER_TABLE1.values()]})
    found = set()
    for record in documents:
        # Not a summary of another kind (paper_analysis.json); sim-to-sim records have two.
        if "success_rate" in record or "mjx_success_rate" in record:
            found |= rates_in({k: record.get(k) for k in fields})
    return found


@pytest.mark.parametrize("path", sorted(readme_figures.README_BLOCKS))
def test_the_generated_blocks_equal_what_the_result_files_give(path):
    with open(path) as f:
        blocks = readme_figures.read_blocks(f.read())
    assert tuple(blocks) == readme_figures.README_BLOCKS[path], (
        f"{path}: blocks missing or out of order"
    )
    for name, text in generated()[path].items():
        assert blocks[name] == text, (
            f"{path}, block {name!r} disagrees with benchmarks/results/: "
            "run `python -m benchmarks.paper --report`"
        )


def test_every_percentage_in_a_generated_block_is_in_a_result_file():
    checked = 0
    for path, named in generated().items():
        for name, text in named.items():
            quoted = percentages(text)
            missing = sorted(set(quoted) - recorded_percentages(BLOCK_FIELDS[name]))
            assert not missing, f"{path}, {name}: {missing}% appear in no result file"
            checked += len(quoted)
    assert checked > 50  # the pattern still finds the figures


def test_the_default_runs_figures_are_its_eval_json():
    with open(f"{readme_figures.DEFAULT_RUN}/eval.json") as f:
        result = json.load(f)
    with open(readme_figures.README_MD) as f:
        block = " ".join(readme_figures.read_blocks(f.read())["default-run"].split())
    assert f"**{round(100 * result['success_rate'])}% success on the 100 test layouts**" in block
    minutes, seconds = divmod(round(result["train_wall_s"]), 60)
    assert f"was {minutes} min {seconds} s" in block
    assert f"scores {round(100 * result['scripted_success_rate'])}%" in block
    assert f"policy scores {100 * result['success_rate_1000']:.1f}%" in block
    with open(f"{readme_figures.DEFAULT_RUN}/run.json") as f:
        about = json.load(f)
    assert about["command"] in block
    for field in ("end_to_end_s", "end_to_end_s_warm", "train_wall_s_warm"):
        if field in about:  # the run again, loading what the first compiled
            minutes, seconds = divmod(round(about[field]), 60)
            assert f"{minutes} min {seconds} s" in block, field
    # the block names how the run chose its result, from the run's own config
    with open(f"{readme_figures.DEFAULT_RUN}/config.json") as f:
        config = json.load(f)["config"]
    chosen = f"the best greedy policy on {config['select_layouts']} selection layouts"
    assert (chosen in block) == bool(config["select_every"])


def test_the_why_block_and_the_recorded_default_run_are_of_the_clis_default_algorithm():
    # A change of run.py's default must bring a new rationale and a new recorded run with it.
    default = run.build_parser().get_default("algo")
    assert readme_figures.DEFAULT_ALGO == default
    with open(f"{readme_figures.DEFAULT_RUN}/eval.json") as f:
        assert json.load(f)["algo"] == default
    with open(readme_figures.README_MD) as f:
        block = readme_figures.read_blocks(f.read())["why-default"]
    assert block.startswith(f"Why {default.upper()} by default:")


def test_the_paired_verdict_follows_the_differences_not_a_fixed_sentence():
    # The why block's second comparison: mixed signs show nothing, a clear lead either way says so.
    noise = readme_figures.paired_verdict([-0.8, -0.5, -0.5, 0.9, 1.2], "ddqn", "dqn")
    assert noise.startswith("a mean of +0.1 points, standard error 0.4: no difference")
    assert readme_figures.paired_verdict([1.5, 2.0, 1.8, 2.2, 1.6], "ddqn", "dqn").endswith(
        "DDQN ahead, so the default stayed"
    )
    behind = readme_figures.paired_verdict([-1.5, -2.0, -1.8, -2.2, -1.6], "ddqn", "dqn")
    assert behind.endswith("DQN ahead, so the default is due to change")


def test_the_readmes_table_of_preset_changes_names_every_stage_and_only_real_levers():
    # The hand table beside the strong block must grow with records.STRONG_HISTORY, and each
    # lever it cites must be a committed lever run.
    with open(readme_figures.README_MD) as f:
        text = f.read()
    section = text.split("## The strong preset on Table I")[1].split("<!-- strong:")[0]
    rows = [line for line in section.split("\n") if line.startswith("| ")]
    folders = " ".join(row.split(" | ")[-1] for row in rows)
    for stage in records.STRONG_HISTORY:
        assert f"`{os.path.basename(stage.folder)}/`" in folders, stage.folder
    cited = re.findall(r"`(strong-[a-z0-9-]+)`", " ".join(row.split(" | ")[1] for row in rows))
    assert len(cited) > 10  # the pattern still finds them
    lever_root = os.path.join("benchmarks", "results", "levers")
    assert [name for name in cited if not os.path.isdir(os.path.join(lever_root, name))] == []


def test_readme_quotes_no_percentage_outside_its_generated_blocks():
    with open(readme_figures.README_MD) as f:
        text = f.read()
    for body in readme_figures.read_blocks(text).values():
        text = text.replace(body, "")
    assert percentages(text) == []


def test_fill_blocks_replaces_only_the_bodies_and_refuses_a_missing_marker():
    opening = readme_figures._OPENING.format(name="a")
    text = f"before\n{opening}\nold 1%\n<!-- /a -->\nafter 2%\n"
    filled = readme_figures.fill_blocks(text, {"a": "new 3%"})
    assert filled == f"before\n{opening}\nnew 3%\n<!-- /a -->\nafter 2%\n"
    assert readme_figures.read_blocks(filled) == {"a": "new 3%"}
    assert readme_figures.fill_blocks(filled, {"a": "new 3%"}) == filled
    with pytest.raises(ValueError, match="no generated block"):
        readme_figures.fill_blocks(text, {"b": "x"})


def test_wrapped_prose_keeps_numbers_and_code_whole_and_starts_no_list():
    text = " ".join(["word"] * 17 + ["`python -m benchmarks.paper table1-dqn-gsp-2-n4`"])
    text += " at 36 000 ticks, " + " ".join(["the 7. and - or #"] * 20)
    lines = readme_figures._wrap(text).split("\n")
    assert all(len(line) <= 100 for line in lines)
    assert any("`python -m benchmarks.paper table1-dqn-gsp-2-n4`" in line for line in lines)
    assert "36 000" in " ".join(line for line in lines if "36" in line)
    assert not any(re.match(r"(\d+[.)]|[-+*#>])( |$)", line) for line in lines)


def test_a_report_on_a_scratch_root_leaves_the_readmes_alone(tmp_path, monkeypatch):
    monkeypatch.setattr(report, "RESULTS_MD", str(tmp_path / "RESULTS.md"))
    monkeypatch.setattr(
        readme_figures, "write_readmes", lambda: pytest.fail("a scratch root rewrote the READMEs")
    )
    monkeypatch.setattr(
        "benchmarks.paper.report.make_record_figures", lambda results, directory, earlier: None
    )
    report.write_report(str(tmp_path))
    assert os.path.isfile(tmp_path / "RESULTS.md")


def test_a_cell_timed_beside_other_work_is_marked_in_the_strong_table():
    with open(os.path.join(readme_figures.STRONG, "table1-dqn-ic-4-n4.json")) as f:
        quiet = json.load(f)
    busy = dict(quiet, name="busy", train_wall_note="trained beside a lever run")
    busier = dict(quiet, name="busier", train_wall_note="trained beside two lever runs")
    quiet = {k: v for k, v in quiet.items() if k != "train_wall_note"}
    cells = {"quiet": quiet, "busy": busy, "busier": busier, "busy again": busy}
    block = readme_figures._strong_block(cells)
    rows = [line for line in block.splitlines() if line.startswith("| DQN-IC")]
    minutes = f"{quiet['train_wall_s'] / 60:.1f}"
    assert rows[0].endswith(f"| {minutes} |")
    # each note gets a number, and cells with the same note share it
    assert [row.rsplit("|", 2)[1].strip() for row in rows[1:]] == [
        f"{minutes} (1)",
        f"{minutes} (2)",
        f"{minutes} (1)",
    ]
    assert "\n(1) trained beside a lever run.\n" in block
    assert "\n(2) trained beside two lever runs.\n" in block
    assert "(3)" not in block


def test_the_paper_budget_sentence_names_each_cell_with_its_seeds_and_1000_layout_score():
    record = {"algo": "dqn", "method": "ic", "obstacles": "2", "ticks": 1_000_000}
    one = dict(record, success_rate=0.5, success_rate_1000=0.123, per_seed={"0": 0.5})
    three = dict(record, algo="ddqn", success_rate=0.0, success_rate_1000=0.0)
    three["per_seed"] = {"0": 0.0, "1": 0.0, "2": 0.0}
    sentence = readme_figures._paper_budget_sentence([one, three])
    assert "1 000 000 ticks on 2 cylinders" in sentence
    assert "DQN-IC 12.3% (1 seed) and DDQN-IC 0.0% (3 seeds)" in sentence
    assert readme_figures._paper_budget_sentence([]) == ""


def test_the_grid_cost_sentence_sums_todays_grid_and_waits_for_every_cell():
    every = cells.grid()
    grid = {c["name"]: dict(c, train_wall_s=90.0 * (1 + (c["robots"] == 8))) for c in every}
    text = readme_figures._current_grid_cost(grid)
    assert (
        f"took {90 * (len(every) + 9) / 3600:.1f} h of training for its {len(every)} cells" in text
    )
    assert "an 8-robot cell (Table II and its control) 3 to 3 min" in text
    assert "a DQN or DDQN cell 2 to 2 min" in text
    del grid[every[0]["name"]]
    assert readme_figures._current_grid_cost(grid).startswith(
        f"The grid has run {len(every) - 1} of its {len(every)} cells"
    )


def test_the_default_run_is_said_to_repeat_its_cell_only_where_the_records_agree():
    from benchmarks.readme_figures import _default_run_against_its_cell

    cell = {"per_seed": {"0": 0.94, "1": 0.95}, "per_seed_1000": {"0": 0.964, "1": 0.97}}
    same = {"eval": {"per_seed": {"0": 0.94}, "per_seed_1000": {"0": 0.964}}}
    assert "repeats its scores" in _default_run_against_its_cell(same, cell)
    retrained = {"eval": {"per_seed": {"0": 0.95}, "per_seed_1000": {"0": 0.969}}}
    said = _default_run_against_its_cell(retrained, cell)
    assert "repeats" not in said and "does not repeat" in said and "(94%)" in said
    assert _default_run_against_its_cell(None, cell) == ""


def test_the_noise_alone_gap_counts_the_second_half_evaluations_and_is_zero_for_a_sure_policy():
    # One seed, one test episode at rate 0.5, one evaluation in the second half: the final test
    # falls below that evaluation when it fails and the evaluation succeeds, a quarter of the time.
    curve = [{"tick": 10, "per_seed": [1.0]}, {"tick": 60, "per_seed": [1.0]}]
    record = {"per_seed_1000": {"0": 0.5}, "per_seed": {"0": 0.0}, "episodes": 1, "ticks": 100}
    record["curve"] = curve
    assert abs(readme_figures._gap_from_noise_alone(record) + 25) < 3
    sure = dict(record, per_seed_1000={"0": 1.0, "1": 1.0})
    assert readme_figures._gap_from_noise_alone(sure) == 0
    many = dict(record, curve=[{"tick": 50 + t, "per_seed": [1.0]} for t in range(5)])
    assert readme_figures._gap_from_noise_alone(many) < -40  # fails and some evaluation succeeds


def test_the_selection_gain_averages_chosen_minus_last_iterate_per_algorithm():
    def lever(algo, chosen, last):
        return {
            "eval": {"algo": algo},
            "validation": {"per_seed": chosen, "per_seed_last_iterate": last},
        }

    levers = {
        "a": lever("dqn", {"0": 0.90, "1": 0.80}, {"0": 0.88, "1": 0.80}),
        "b": lever("dqn", {"0": 0.70}, {"0": 0.66}),
        "c": lever("td3", {"0": 0.5, "1": 0.6}, {"0": 0.4}),  # seed 1 has no last iterate
        "d": lever("ddqn", {"0": 0.5}, {}),
    }
    sentence = readme_figures._selection_gain_sentence(levers)
    # DQN: +2, 0, +4 points: mean +2.0, standard error 2 / sqrt(3) = 1.15
    assert "DQN +2.0 (standard error 1.2, 3 seeds)" in sentence
    assert "TD3" not in sentence and "DDQN" not in sentence  # one seed, or none, says nothing
    assert readme_figures._selection_gain_sentence({"d": levers["d"]}) == ""
