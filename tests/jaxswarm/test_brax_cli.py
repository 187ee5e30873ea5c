"""brax's trainers from the command line: a tiny run writes the files every run writes."""

import json

import pytest

from jaxswarm.run import main


def sets(*fields):
    return [arg for field in fields for arg in ("--set", field)]


# Small everything: 2 brax evaluations of 4 short episodes, 200-tick episodes, one epoch.
TINY = ["--steps", "20", "--envs", "16", "--eval-large", "0", "--no-progress"] + sets(
    "env.max_steps=200", "num_evals=2", "num_eval_envs=4"
)
TINY_ALGO = {
    "brax-ppo": sets("ppo.batch_size=16", "ppo.num_minibatches=2", "ppo.unroll_length=5"),
    "brax-sac": sets("sac.min_replay_size=64", "sac.batch_size=32"),
}


@pytest.mark.parametrize("algo", sorted(TINY_ALGO))
def test_a_brax_run_writes_its_evaluation_on_the_test_layouts(tmp_path, algo):
    out = tmp_path / "run"
    assert main(["--algo", algo, "--out", str(out), *TINY, *TINY_ALGO[algo]]) == 0
    report = json.loads((out / "eval.json").read_text())
    assert report["algo"] == algo and report["method"] == "ctce"
    assert report["episodes"] >= 100 and 0.0 <= report["success_rate"] <= 1.0
    assert set(report["per_seed"]) == {"0"}
    assert report["ticks"] >= 20  # brax rounds up to whole epochs, never down
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["tick"] for r in rows][0] == 0 and len(rows) == 2  # one per brax evaluation
    assert all("episode_success" in r for r in rows)
    assert (out / "policies" / "seed_0").is_file()
    assert (out / "learning_curve.png").is_file() and (out / "trajectories.png").is_file()


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--algo", "brax-ppo", "--method", "ic"], "centralised"),
        (["--algo", "brax-ppo", "--set", "ppo.nope=1"], "nope"),
        (["--algo", "brax-ppo", "--envs", "48"], "multiple of num_envs=48"),
        (["--algo", "brax-trpo"], "brax-ppo"),
        (["--algo", "brax-sac", "--resume"], "needs --out"),
    ],
)
def test_bad_brax_arguments_exit_2_with_one_line(tmp_path, capsys, argv, needle):
    if "--resume" not in argv:
        argv = argv + ["--out", str(tmp_path / "run")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_a_short_sac_run_still_trains(monkeypatch):
    # brax's SAC refuses a budget at or under its replay prefill; ours caps the prefill instead.
    from brax.training.agents.sac import train as sac

    from jaxswarm import brax_train

    seen = {}
    monkeypatch.setattr(sac, "train", lambda **kwargs: seen.update(kwargs))
    config = brax_train.brax_config(algo="brax-sac", total_ticks=10, num_envs=256)
    brax_train.train(config, seed=0)
    assert seen["min_replay_size"] == 10 * 256 // 2 < seen["num_timesteps"]
    long_run = brax_train.brax_config(algo="brax-sac", total_ticks=20_000)
    brax_train.train(long_run, seed=0)
    assert seen["min_replay_size"] == long_run.sac.min_replay_size
