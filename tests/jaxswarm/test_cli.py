"""The command line: user mistakes exit with code 2 and one line; a tiny run writes its files."""

import json
import os
import subprocess
import sys

import pytest

from jaxswarm.run import main


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--algo", "sac"], "algo"),
        (["--robots", "0"], "robots"),
        (["--steps", "-3"], "steps"),
        (["--method", "telepathy"], "method"),
        (["--obstacles", "7"], "obstacles"),
        (["--set", "td3.gamma"], "FIELD=VALUE"),
        (["--set", "td3.nope=1"], "nope"),
        (["--preset", "slow"], "preset"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, capsys, argv, needle):
    code = main(argv + ["--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_resume_without_a_run_exits_2(tmp_path, capsys):
    assert main(["--out", str(tmp_path / "empty"), "--resume"]) == 2
    assert "config.json" in capsys.readouterr().err


def test_unreadable_checkpoint_exits_2(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text("{not json")
    assert main(["--out", str(out), "--resume"]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_process_exit_code_is_2_without_traceback(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "jaxswarm.run", "--algo", "nope", "--out", str(tmp_path / "r")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_tiny_run_writes_its_outputs_and_resumes(tmp_path):
    out = str(tmp_path / "run")
    argv = [
        "--algo",
        "ddqn",
        "--method",
        "ic",
        "--steps",
        "40",
        "--envs",
        "2",
        "--set",
        "chunk_ticks=20",
        "--set",
        "env.max_steps=30",
        "--set",
        "learning_starts=5",
        "--set",
        "ddqn.batch_size=8",
        "--set",
        "ddqn.buffer_size=1000",
        "--eval-episodes",
        "2",
        "--no-progress",
        "--out",
        out,
    ]
    assert main(argv) == 0
    for name in [
        "config.json",
        "metrics.jsonl",
        "eval.json",
        "learning_curve.png",
        "trajectories.png",
        "checkpoints",
    ]:
        assert os.path.exists(os.path.join(out, name)), name
    report = json.load(open(os.path.join(out, "eval.json")))
    assert 0.0 <= report["success_rate"] <= 1.0 and report["episodes"] == 2
    assert set(report["per_seed"]) == {"0"}
    assert len(open(os.path.join(out, "metrics.jsonl")).readlines()) == 2
    # the run is complete: --resume has nothing left to train and evaluates the same policy
    assert main(["--out", out, "--resume", "--eval-episodes", "2", "--no-progress"]) == 0
    again = json.load(open(os.path.join(out, "eval.json")))
    assert again["per_seed"] == report["per_seed"]


def test_scripted_baseline_reports_its_success(tmp_path):
    # With no obstacles the turn-to-goal controller arrives in every layout (tests/envs), so
    # the CLI must report 100%; a broken controller or a broken count would not.
    out = str(tmp_path / "scripted")
    argv = ["--algo", "scripted", "--obstacles", "0", "--eval-episodes", "3", "--out", out]
    assert main(argv) == 0
    report = json.load(open(os.path.join(out, "eval.json")))
    assert report["policy"] == "scripted" and report["episodes"] == 3
    assert report["success_rate"] == 1.0
    assert 100 < report["mean_length"] < 2500  # it crossed the arena, inside the time limit
    assert os.path.exists(os.path.join(out, "trajectories.png"))
