"""Every flag of `jaxswarm.run` and `jaxswarm.eval` given a wrong type, a value out of range or a
conflicting partner: each exits 2 with one line and no traceback, before anything compiles."""

import json
import os

import pytest

from jaxswarm import eval as eval_cli
from jaxswarm import run as run_cli

RUN_CASES = [
    # wrong types
    ["--robots", "four"], ["--steps", "1.5"], ["--envs", "x"], ["--seeds", "[]"],
    ["--seed", "0x"], ["--eval-episodes", "ten"], ["--eval-large", "1e3"],
    ["--set", "num_envs=many"], ["--set", "dqn.layer_norm=maybe"], ["--set", "dqn.hidden=64"],
    ["--set", "n_step=2.5"], ["--set", "policy_ema_tau=fast"],
    # out of range
    ["--robots", "0"], ["--robots", "17"], ["--steps", "-1"], ["--steps", "10000000000"],
    ["--envs", "0"], ["--seeds", "0"], ["--eval-episodes", "0"], ["--eval-large", "-5"],
    ["--set", "n_step=0"], ["--set", "policy_ema_tau=1.5"], ["--set", "dqn.gamma=1.5"],
    ["--set", "td3.tau=-1"], ["--set", "env.max_steps=0"], ["--set", "chunk_ticks=0"],
    # unknown names and values
    ["--algo", "sac"], ["--method", "telepathy"], ["--obstacles", "7"], ["--preset", "slow"],
    ["--set", "nope=1"], ["--set", "dqn.nope=1"], ["--set", "no-equals-sign"], ["--bogus"],
    ["--steps"],
    # conflicting combinations
    ["--method", "gk", "--robots", "1"], ["--resume"], ["--resume", "--algo", "td3"],
    ["--envs", "4096", "--set", "dqn.buffer_size=100"],
    ["--coordinator", "127.0.0.1:1", "--num-processes", "2", "--process-id", "2"],
    ["--coordinator", "127.0.0.1:1", "--num-processes", "2", "--seeds", "1"],
    ["--coordinator", "127.0.0.1:1", "--algo", "scripted"],
]  # fmt: skip


@pytest.mark.parametrize("argv", RUN_CASES, ids=" ".join)
def test_run_refuses_with_one_line(tmp_path, capsys, argv):
    out = str(tmp_path / "run")
    if argv[:1] == ["--resume"] and len(argv) > 1:
        os.makedirs(out)
        with open(os.path.join(out, "config.json"), "w") as f:
            json.dump({}, f)
    if argv != ["--resume"]:
        argv = argv + ["--out", out]
    code = run_cli.main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err
    assert "Traceback" not in err


@pytest.fixture
def run_folder(tmp_path):
    """A folder shaped like a run (config.json, checkpoints/): the mistakes are found first."""
    folder = tmp_path / "run"
    (folder / "checkpoints").mkdir(parents=True)
    (folder / "config.json").write_text("{}")
    return str(folder)


EVAL_CASES = [
    [], ["--obstacles", "7"], ["--robots", "many"], ["--robots", "0"], ["--robots", "17"],
    ["--episodes", "0"], ["--episodes", "1.5"], ["--episodes", "1000000"],
    ["--layout-seed", "-1"], ["--layout-seed", "x"], ["--layout-seed", str(2**32)],
    ["--stochastic", "yes"], ["--failures=1"], ["--bogus"],
]  # fmt: skip


@pytest.mark.parametrize("argv", EVAL_CASES, ids=lambda a: " ".join(a) or "no-run")
def test_eval_refuses_with_one_line(run_folder, capsys, argv):
    code = eval_cli.main(([run_folder] if argv else []) + argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err


@pytest.mark.parametrize("missing", ["config.json", "checkpoints"])
def test_eval_of_a_folder_that_is_no_run_exits_2(run_folder, capsys, missing):
    path = os.path.join(run_folder, missing)
    os.rmdir(path) if os.path.isdir(path) else os.remove(path)
    assert eval_cli.main([run_folder]) == 2
    assert "no " + missing.split(".")[0] in capsys.readouterr().err
