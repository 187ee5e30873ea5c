"""One run over several processes (hosts) with `jax.distributed`: the seeds are dealt out.

    python -m jaxswarm.run --seeds 8 --out RUN --coordinator HOST:PORT --num-processes 2 \\
        --process-id I                       # on each host, I = 0 and 1

Process I trains a contiguous block of the seeds (`seed_block`) in RUN/process-I/, a complete
run folder of its own (checkpoints, metrics, eval.json, `--resume`), on its local devices as a
single-process run would. When every process has evaluated, the per-seed scores are gathered
over the processes (`gather_scores`) and process 0 writes RUN/eval.json with all the seeds. Each
seed runs the program it runs alone, so the scores equal a one-process run's
(tests/jaxswarm/test_distributed.py starts two processes on the loopback address).
"""

import json
import os

import jax


def initialize(coordinator: str, num_processes: int, process_id: int) -> None:
    """Joins the run's processes (before anything starts JAX's backend)."""
    jax.distributed.initialize(
        coordinator_address=coordinator, num_processes=num_processes, process_id=process_id
    )


def seed_block(first_seed: int, num_seeds: int, process_id: int, num_processes: int):
    """(first seed, count) of process `process_id`: blocks as even as the count allows."""
    base, extra = divmod(num_seeds, num_processes)
    start = process_id * base + min(process_id, extra)
    return first_seed + start, base + (process_id < extra)


def process_folder(out: str, process_id: int) -> str:
    return os.path.join(out, f"process-{process_id}")


# A process may finish its seeds hours after another: the exchange waits that long.
GATHER_TIMEOUT_MS = 24 * 3600 * 1000


def _client():
    """The coordination service's client that `jax.distributed.initialize` started (JAX keeps
    it in `jax._src.distributed`; orbax reaches it the same way)."""
    from jax._src import distributed as jax_distributed

    return jax_distributed.global_state.client


def gather_scores(name: str, scores: dict) -> dict:
    """{seed: score} of this process -> {seed: score} of every process's seeds.

    The scores go through the coordination service's key-value store as JSON, not through a
    collective: a collective's connection gives up after 30 s, and processes finish their seeds
    minutes or hours apart. Floats travel exactly (JSON writes their shortest exact form).
    """
    client = _client()
    client.key_value_set(f"jaxswarm/{name}/{jax.process_index()}", json.dumps(scores))
    merged = {}
    for index in range(jax.process_count()):
        value = client.blocking_key_value_get(f"jaxswarm/{name}/{index}", GATHER_TIMEOUT_MS)
        merged.update(json.loads(value))
    return dict(sorted(merged.items(), key=lambda item: int(item[0])))
