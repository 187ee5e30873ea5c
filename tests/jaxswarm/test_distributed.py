"""One run over two processes (jax.distributed on the loopback address) equals one process."""

import json
import os
import socket
import subprocess
import sys

import jax
import numpy as np

from jaxswarm import distributed
from jaxswarm.analysis import load_run

from .tiny_runs import TINY_RUN


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_seed_blocks_cover_the_seeds_once_each():
    blocks = [distributed.seed_block(10, 5, i, 2) for i in range(2)]
    assert blocks == [(10, 3), (13, 2)]
    seeds = [s for first, count in blocks for s in range(first, first + count)]
    assert seeds == list(range(10, 15))


def test_two_processes_train_each_seed_exactly_as_one_process(tiny_run_alone, tmp_path):
    one, two = tiny_run_alone, str(tmp_path / "two")
    run = [sys.executable, "-m", "jaxswarm.run", *TINY_RUN]
    flags = ["--out", two, "--coordinator", f"127.0.0.1:{_free_port()}", "--num-processes", "2"]
    processes = [
        subprocess.Popen([*run, *flags, "--process-id", str(i)], stdout=subprocess.PIPE, text=True)
        for i in (1, 0)
    ]
    outputs = [p.communicate(timeout=600)[0] for p in processes]
    assert [p.returncode for p in processes] == [0, 0], outputs
    assert "all 3 seeds over 2 processes" in outputs[1]
    with open(os.path.join(one, "eval.json")) as f:
        alone = json.load(f)
    with open(os.path.join(two, "eval.json")) as f:
        merged = json.load(f)
    assert merged["per_seed"] == alone["per_seed"] and merged["num_processes"] == 2
    assert merged["success_rate"] == alone["success_rate"]
    # Every process's trained learners, read back here in one process, to the last bit.
    _, carries, seeds = load_run(one)
    for process, expected in ((0, [0, 1]), (1, [2])):
        _, theirs, their_seeds = load_run(distributed.process_folder(two, process))
        assert their_seeds == expected
        for index, seed in enumerate(their_seeds):
            for a, b in zip(jax.tree.leaves(carries.learner), jax.tree.leaves(theirs.learner),
                            strict=True):  # fmt: skip
                np.testing.assert_array_equal(np.asarray(a)[seeds.index(seed)],
                                              np.asarray(b)[index])  # fmt: skip
