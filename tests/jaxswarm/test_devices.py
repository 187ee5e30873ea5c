"""Seeds spread over devices train exactly as on one: `python -m jaxswarm.run --seeds 2` on a
CPU split into 2 devices gives bit-identical per-seed results, and eval.json says 2 devices."""

import json
import os
import subprocess
import sys

import jax

from jaxswarm import devices

TINY_RUN = [
    "--algo", "dqn", "--method", "gsp", "--steps", "40", "--envs", "2", "--seeds", "3",
    "--set", "env.max_steps=60", "--set", "learning_starts=5", "--set", "dqn.batch_size=16",
    "--set", "dqn.hidden=[16, 16]", "--set", "chunk_ticks=20", "--eval-episodes", "4",
    "--eval-large", "0", "--no-progress",
]  # fmt: skip


def _run(out, device_count):
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={device_count}")
    subprocess.run(
        [sys.executable, "-m", "jaxswarm.run", *TINY_RUN, "--out", out], env=env, check=True
    )
    with open(os.path.join(out, "eval.json")) as f:
        report = json.load(f)
    with open(os.path.join(out, "metrics.jsonl")) as f:
        rows = [json.loads(line) for line in f]
    return report, [(r["tick"], r["loss"], r["train_success"]) for r in rows]


def test_seeds_on_two_devices_equal_seeds_on_one(tmp_path):
    one, one_rows = _run(str(tmp_path / "one"), 1)
    two, two_rows = _run(str(tmp_path / "two"), 2)
    assert one["num_devices"] == 1 and two["num_devices"] == 2
    assert two["per_seed"] == one["per_seed"]
    assert two_rows == one_rows  # every chunk's summed losses, to the last bit


def test_seeds_go_round_robin_over_the_devices():
    cpu = jax.devices()[0]
    assert devices.seed_devices(3, ["a", "b"]) == ["a", "b", "a"]
    assert devices.seed_devices(2, [cpu]) == [cpu, cpu]
    placed = devices.place([{"x": jax.numpy.zeros(2)}, {"x": jax.numpy.ones(2)}], [cpu, cpu])
    assert placed[0]["x"].devices() == {cpu} and devices.devices_used(placed) == 1
