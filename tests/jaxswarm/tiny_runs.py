"""The CLI's tiny run that the device and process tests compare, and how they start it."""

import json
import os
import subprocess
import sys

# 3 seeds: round robin over 2 devices, blocks of 2 and 1 over 2 processes; 4 environments, two
# per device when they are split; a policy chosen on 3 selection layouts after every chunk.
TINY_RUN = [
    "--algo", "dqn", "--method", "gsp", "--steps", "40", "--envs", "4", "--seeds", "3",
    "--set", "env.max_steps=60", "--set", "learning_starts=5", "--set", "dqn.batch_size=16",
    "--set", "dqn.hidden=[16, 16]", "--set", "chunk_ticks=20", "--set", "select_every=1",
    "--set", "select_layouts=3", "--eval-episodes", "4",
    "--eval-large", "0", "--no-progress",
]  # fmt: skip


def with_devices(count):
    """os.environ for a process whose CPU is split into `count` devices (other XLA flags kept)."""
    flags = os.environ.get("XLA_FLAGS", "")
    return dict(os.environ, XLA_FLAGS=f"{flags} --xla_force_host_platform_device_count={count}")


def run_tiny(out, device_count=1, extra=()):
    """TINY_RUN (with `extra`) in a process with `device_count` devices -> (eval.json,
    [(tick, loss, train_success, mean_reward)] of metrics.jsonl)."""
    argv = [sys.executable, "-m", "jaxswarm.run", *TINY_RUN, *extra, "--out", out]
    subprocess.run(argv, env=with_devices(device_count), check=True)
    return read_tiny(out)


def read_tiny(out):
    with open(os.path.join(out, "eval.json")) as f:
        report = json.load(f)
    with open(os.path.join(out, "metrics.jsonl")) as f:
        rows = [json.loads(line) for line in f]
    return report, [(r["tick"], r["loss"], r["train_success"], r["mean_reward"]) for r in rows]
