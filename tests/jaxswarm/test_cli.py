"""The command line: user mistakes exit with code 2 and one line; a tiny run writes its files."""

import json
import os
import random
import signal
import subprocess
import sys
import time

import jax
import numpy as np
import pytest

from jaxswarm.run import main
from tests.drawing import TRAJECTORY_COLOUR, assert_drawn

from .test_train import leaves_equal
from .tiny_runs import run_tiny


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--algo", "sac"], "algo"),
        (["--robots", "0"], "robots"),
        (["--steps", "-3"], "steps"),
        (["--method", "telepathy"], "method"),
        (["--obstacles", "7"], "obstacles"),
        (["--set", "td3.gamma"], "FIELD=VALUE"),
        (["--set", "td3.nope=1"], "'td3.nope'"),
        (["--set", "dqn.lr=abc"], "dqn.lr='abc' is not a valid float"),
        (["--set", "env.action_repeat=0"], "env.action_repeat=0 is not allowed"),
        (["--preset", "slow"], "preset"),
        (["--eval-large", "-1"], "eval-large"),
        (["--checkpoint-every", "-1"], "--checkpoint-every -1.0 is out of range"),
        (["--checkpoint-every", "nan"], "--checkpoint-every nan is out of range"),
        (["--steps", "10000000000"], "int32 counters hold; allowed at most 67108863"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, capsys, argv, needle):
    code = main(argv + ["--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("out", ["/proc/no/such/folder", "a-file"])
def test_an_unwritable_out_exits_2_with_one_line(tmp_path, capsys, out):
    if out == "a-file":
        out = str(tmp_path / "a-file")
        open(out, "w").close()
    assert main(["--out", out, "--steps", "10"]) == 2
    err = capsys.readouterr().err.strip()
    assert "is not a writable folder" in err and len(err.splitlines()) == 1


def test_resume_refuses_a_flag_that_would_change_the_run(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text("{}")  # never read: the refusal comes first
    assert main(["--out", str(out), "--resume", "--steps", "800", "--set", "n_step=2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--steps, --set would change it" in err and len(err.splitlines()) == 1


def test_a_fresh_run_into_an_earlier_runs_folder_exits_2_and_leaves_it_alone(tmp_path, capsys):
    out = tmp_path / "run"
    (out / "checkpoints" / "6000").mkdir(parents=True)
    (out / "checkpoints" / "60000").mkdir()
    (out / "config.json").write_text('{"earlier": true}')
    assert main(["--out", str(out), "--steps", "800"]) == 2
    err = capsys.readouterr().err.strip()
    assert "tick 60000" in err and "--resume" in err and len(err.splitlines()) == 1
    assert (out / "config.json").read_text() == '{"earlier": true}'
    assert sorted(os.listdir(out)) == ["checkpoints", "config.json"]


@pytest.mark.parametrize("every_s", ["0", "1e6"])
def test_a_non_finite_loss_stops_the_run_naming_the_tick_and_keeping_the_checkpoint(
    tmp_path, capsys, every_s
):
    out = tmp_path / "run"
    # An absurd learning rate: the first updates (after tick 150) blow the Q network up.
    argv = ["--algo", "dqn", "--method", "ic", "--steps", "300", "--envs", "2",
            "--set", "chunk_ticks=100", "--set", "dqn.lr=1e30", "--set", "learning_starts=150",
            "--set", "dqn.batch_size=16", "--set", "dqn.hidden=[16, 16]", "--eval-large", "0",
            "--checkpoint-every", every_s, "--no-progress", "--out", str(out)]  # fmt: skip
    assert main(argv) == 3
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    # Found by replaying from the newest checkpoint: after the first chunk, or with a long
    # interval none at all, so from the start.
    assert "the TD loss of seed 0 became nan at tick 152" in err
    saved = ["100"] if every_s == "0" else []
    assert ("last good checkpoint (tick 100)" if saved else "there was no checkpoint yet") in err
    folder = out / "checkpoints"
    assert (sorted(os.listdir(folder)) if folder.exists() else []) == saved
    # metrics.jsonl ends where the checkpoint does: a resumed run logs no chunk twice
    ticks = [json.loads(line)["tick"] for line in open(out / "metrics.jsonl")]
    assert ticks == [int(tick) for tick in saved]
    assert not (out / "eval.json").exists()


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


# A run long enough to be killed half-way through its training: 12 chunks of 50 ticks of 100
# updates each, with GSP; 60-tick evaluation episodes.
KILLABLE = [
    "--algo", "ddqn", "--method", "gsp", "--steps", "600", "--envs", "2",
    "--set", "chunk_ticks=50", "--set", "updates_per_tick=100", "--set", "env.max_steps=60",
    "--set", "learning_starts=5", "--set", "ddqn.batch_size=32", "--set", "ddqn.buffer_size=5000",
    "--set", "ddqn.hidden=[32, 32]", "--set", "gsp.hidden=[8, 8]", "--set", "gsp.batch_size=8",
    "--set", "gsp.buffer_size=1000", "--set", "select_every=2", "--set", "select_layouts=3",
    "--set", "select_from=250", "--eval-episodes", "3", "--eval-large", "4",
    "--checkpoint-every", "0", "--no-progress",
]  # fmt: skip
CHUNKS = 12


def _cli(*argv):
    return [sys.executable, "-m", "jaxswarm.run", *argv]


def _metrics(folder):
    """metrics.jsonl rows without their wall-clock fields."""
    rows = [json.loads(line) for line in open(os.path.join(folder, "metrics.jsonl"))]
    return [{k: v for k, v in row.items() if k not in ("wall_s", "chunk_s")} for row in rows]


def _eval(folder):
    """eval.json less what says how the process ran rather than what it computed: its minutes,
    and how full the compilation cache was when it started."""
    report = json.load(open(os.path.join(folder, "eval.json")))
    report.pop("train_wall_s")
    report.pop("compile_cache")
    return report


def _seed_carry(folder, index):
    from jaxswarm.analysis import load_run

    _, carry, _ = load_run(folder)
    return jax.tree.map(lambda x: x[index], carry)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Seed 1 of KILLABLE trained without interruption, in this process."""
    out = str(tmp_path_factory.mktemp("cli") / "reference")
    assert main([*KILLABLE, "--seed", "1", "--out", out]) == 0
    return out


def test_a_run_writes_its_outputs(reference):
    for name in [
        "config.json",
        "metrics.jsonl",
        "eval.json",
        "learning_curve.png",
        "trajectories.png",
        "checkpoints",
    ]:
        assert os.path.exists(os.path.join(reference, name)), name
    report = json.load(open(os.path.join(reference, "eval.json")))
    assert 0.0 <= report["success_rate"] <= 1.0 and report["episodes"] == 3
    assert set(report["per_seed"]) == {"1"} and report["ticks"] == 600
    # the second test set: its own layouts, scored for the policy and the scripted controller
    assert report["episodes_1000"] == 4 and set(report["per_seed_1000"]) == {"1"}
    assert 0.0 <= report["scripted_success_rate_1000"] <= 1.0
    assert_drawn(os.path.join(reference, "learning_curve.png"))
    assert_drawn(os.path.join(reference, "trajectories.png"), TRAJECTORY_COLOUR)
    # the chosen policy (select_every=2, select_from=250): scored every second chunk from tick
    # 300 on, the last iterate beside it
    assert report["policy"] == "chosen on the selection layouts"
    assert report["chosen_tick"]["1"] in range(300, 601, 100)
    assert set(report["per_seed_last_iterate"]) == {"1"}
    rows = _metrics(reference)
    assert [len(row.get("select_per_seed", [])) for row in rows] == [0] * 5 + [1, 0] * 3 + [1]
    assert rows[-1]["chosen_tick_per_seed"] == [report["chosen_tick"]["1"]]
    assert [row["tick"] for row in rows] == [50 * (i + 1) for i in range(CHUNKS)]
    assert all(np.isfinite(row["loss"]) and row["loss"] > 0 for row in rows[1:])


def test_seed_i_of_a_batch_is_seed_i_alone_in_another_process(tiny_run_alone, tmp_path):
    alone = str(tmp_path / "alone")
    run_tiny(alone, extra=["--seed", "1", "--seeds", "1"])  # the last --seeds counts
    batch = tiny_run_alone  # seeds 0, 1 and 2, one after another in one process
    alone_carry, batch_carry = _seed_carry(alone, 0), _seed_carry(batch, 1)
    assert leaves_equal(alone_carry.learner.params, batch_carry.learner.params)
    assert leaves_equal(alone_carry, batch_carry)
    assert _eval(alone)["per_seed"]["1"] == _eval(batch)["per_seed"]["1"]
    assert _eval(alone)["chosen_tick"]["1"] == _eval(batch)["chosen_tick"]["1"]
    # and seed 0 of the batch is another run
    assert not leaves_equal(_seed_carry(batch, 0).learner.params, alone_carry.learner.params)


def test_killed_run_resumes_to_the_uninterrupted_result(reference, tmp_path):
    out = str(tmp_path / "killed")
    metrics = os.path.join(out, "metrics.jsonl")
    proc = subprocess.Popen(
        _cli(*KILLABLE, "--seed", "1", "--out", out),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if os.path.exists(metrics) and len(open(metrics).readlines()) >= 2:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    rows_at_kill = len(open(metrics).readlines())
    assert 2 <= rows_at_kill < CHUNKS, f"killed at {rows_at_kill} of {CHUNKS} chunks"
    assert not os.path.exists(os.path.join(out, "eval.json"))

    resume = ["--out", out, "--resume", "--eval-episodes", "3", "--eval-large", "4"]
    assert main([*resume, "--no-progress"]) == 0
    assert _metrics(out) == _metrics(reference)  # losses and rewards of every chunk
    assert _eval(out) == _eval(reference)
    assert leaves_equal(_seed_carry(out, 0), _seed_carry(reference, 0))


@pytest.mark.slow
def test_kills_at_random_moments_never_change_the_result(reference, tmp_path):
    """kill -9 at seeded random moments of a whole run (compiling, training, writing a
    checkpoint, evaluating, writing eval.json and the plots), resuming after each: the finished
    run equals the uninterrupted one."""
    out = str(tmp_path / "killed")
    moments = random.Random(20261215)
    kills = 0
    for _ in range(8):
        started = os.path.exists(os.path.join(out, "config.json"))
        argv = [
            "--out", out, "--resume", "--no-progress", "--eval-episodes", "3", "--eval-large", "4"
        ] if started else [*KILLABLE, "--seed", "1", "--out", out]  # fmt: skip
        proc = subprocess.Popen(_cli(*argv), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            _, err = proc.communicate(timeout=moments.uniform(3.0, 30.0))
            assert proc.returncode == 0, err.decode()[-2000:]
            if os.path.exists(os.path.join(out, "eval.json")):
                break
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.communicate()
            kills += 1
    else:  # the last resume runs to the end undisturbed
        assert main(["--out", out, "--resume", "--no-progress", "--eval-episodes", "3",
                     "--eval-large", "4"]) == 0  # fmt: skip
    assert kills >= 2, "no kill landed: widen the moments"
    assert _metrics(out) == _metrics(reference)
    assert _eval(out) == _eval(reference)
    assert leaves_equal(_seed_carry(out, 0), _seed_carry(reference, 0))


@pytest.mark.slow
@pytest.mark.parametrize("point", ["checkpoint:digests", "write:metrics.jsonl", "write:eval.json"])
def test_a_kill_inside_a_write_is_survived(reference, tmp_path, point):
    """SIGKILL at a chosen point of a write (JAXSWARM_FAULT): inside a checkpoint, between
    orbax's commit and the checksums; with metrics.jsonl or eval.json written beside its
    target but not yet renamed over it. The resumed run equals the uninterrupted one."""
    out = str(tmp_path / "run")
    env = dict(os.environ, JAXSWARM_FAULT=point)
    proc = subprocess.run(_cli(*KILLABLE, "--seed", "1", "--out", out), env=env,
                          capture_output=True, timeout=600)  # fmt: skip
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-2000:]
    assert not os.path.exists(os.path.join(out, "eval.json"))
    resume = ["--out", out, "--resume", "--no-progress", "--eval-episodes", "3"]
    assert main([*resume, "--eval-large", "4"]) == 0
    assert _metrics(out) == _metrics(reference)
    assert _eval(out) == _eval(reference)
    assert leaves_equal(_seed_carry(out, 0), _seed_carry(reference, 0))


def test_scripted_baseline_reports_its_success(tmp_path):
    # With no obstacles the turn-to-goal controller arrives in every layout (tests/envs), so
    # the CLI must report 100%; a broken controller or a broken count would not.
    out = str(tmp_path / "scripted")
    argv = ["--algo", "scripted", "--obstacles", "0", "--eval-episodes", "3", "--out", out]
    assert main([*argv, "--eval-large", "2"]) == 0
    report = json.load(open(os.path.join(out, "eval.json")))
    assert report["policy"] == "scripted" and report["episodes"] == 3
    assert report["success_rate"] == 1.0
    assert report["episodes_1000"] == 2 and report["success_rate_1000"] == 1.0
    assert 100 < report["mean_length"] < 2500  # it crossed the arena, inside the time limit
    assert_drawn(os.path.join(out, "trajectories.png"), TRAJECTORY_COLOUR)


def test_progress_pools_the_last_chunks_episodes_with_an_interval():
    from jaxswarm.run import recent_training_success

    assert recent_training_success([{"episodes": [0], "train_success": 0.0}]) is None
    old = [{"episodes": [50], "train_success": 0.0}] * 3  # outside the window
    recent = [
        {"episodes": [30, 10], "train_success": 1.0},  # two seeds: 40 episodes, 40 successes
        {"episodes": [60], "train_success": 0.5},
    ]
    rate, low, high, episodes = recent_training_success(old + recent, num_chunks=2)
    assert episodes == 100
    assert rate == pytest.approx(0.7)
    # Wilson's interval for 70 of 100, as tabulated: 0.604 to 0.781.
    assert (low, high) == pytest.approx((0.6040, 0.7810), abs=5e-4)
    # At 0 of 32 it is not the empty 0%-0% of the normal approximation.
    _, low, high, _ = recent_training_success([{"episodes": [32], "train_success": 0.0}])
    assert low == 0.0 and high == pytest.approx(0.1072, abs=5e-4)
