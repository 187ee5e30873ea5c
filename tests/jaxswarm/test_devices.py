"""Seeds spread over devices train exactly as on one: `python -m jaxswarm.run --seeds 3` on a
CPU split into 2 devices gives bit-identical per-seed results, and eval.json says 2 devices.
With --shard-envs a seed's environments are split over the devices instead: the learner, the
replay buffer and the environments stay bit-identical; only the logged reward sums, reduced
across the devices in another order, may differ (within 1e-5 relative)."""

import subprocess
import sys

import jax
import numpy as np

from jaxswarm import devices
from jaxswarm.analysis import load_run

from .tiny_runs import TINY_RUN, read_tiny, run_tiny, with_devices


def test_seeds_on_two_devices_equal_seeds_on_one(tiny_run_alone, tmp_path):
    one, one_rows = read_tiny(tiny_run_alone)
    two, two_rows = run_tiny(str(tmp_path / "two"), 2)
    assert one["num_devices"] == 1 and two["num_devices"] == 2
    assert two["per_seed"] == one["per_seed"]
    assert two_rows == one_rows  # every chunk's summed losses, to the last bit
    # the CPU it ran on: a run may not repeat bit for bit on another kind
    cpu = devices.host_cpu()
    assert {k: one[k] for k in cpu} == cpu


def test_a_seeds_environments_split_over_two_devices_learn_exactly_as_on_one(
    tiny_run_alone, tmp_path
):
    one, one_rows = read_tiny(tiny_run_alone)
    two, two_rows = run_tiny(str(tmp_path / "two"), 2, ["--shard-envs"])
    assert one["num_devices"] == 1 and two["num_devices"] == 2
    assert two["per_seed"] == one["per_seed"]
    assert [r[:3] for r in two_rows] == [r[:3] for r in one_rows]
    np.testing.assert_allclose([r[3] for r in two_rows], [r[3] for r in one_rows], rtol=1e-5)
    _, carry_one, _ = load_run(tiny_run_alone)
    _, carry_two, _ = load_run(str(tmp_path / "two"))
    for part in ("learner", "replay", "env_state", "obs"):
        leaves = zip(
            jax.tree.leaves(getattr(carry_one, part)),
            jax.tree.leaves(getattr(carry_two, part)),
            strict=True,
        )
        for a, b in leaves:
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=part)


def test_shard_envs_needs_a_multiple_of_the_devices(tmp_path):
    env = with_devices(2)
    argv = [*TINY_RUN, "--shard-envs", "--envs", "3", "--out", str(tmp_path / "run")]
    done = subprocess.run([sys.executable, "-m", "jaxswarm.run", *argv], env=env,
                          capture_output=True, text=True)  # fmt: skip
    assert done.returncode == 2 and "not a multiple of the 2 devices" in done.stderr


def test_seeds_go_round_robin_over_the_devices():
    cpu = jax.devices()[0]
    assert devices.seed_devices(3, ["a", "b"]) == ["a", "b", "a"]
    assert devices.seed_devices(2, [cpu]) == [cpu, cpu]
    placed = devices.place([{"x": jax.numpy.zeros(2)}, {"x": jax.numpy.ones(2)}], [cpu, cpu])
    assert placed[0]["x"].devices() == {cpu} and devices.devices_used(placed) == 1


def test_the_host_cpu_is_read_from_the_first_core_and_its_vector_flags(tmp_path):
    block = "processor\t: {}\nmodel name\t: AMD EPYC 9R14\ncpu family\t: 25\nmodel\t\t: 17\n"
    flags = "flags\t\t: fpu sse2 avx avx2 fma avx512f avx512bw avx512vl avx512_bf16 sha_ni\n"
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("\n".join(block.format(i) + flags for i in range(2)))
    assert devices.host_cpu(str(cpuinfo)) == {
        "cpu_model": "AMD EPYC 9R14",
        "cpu_family_model": "25/17",
        "cpu_flags": ["avx512f", "avx512bw", "avx512vl", "avx512_bf16", "avx2", "fma", "avx"],
    }
    missing = devices.host_cpu(str(tmp_path / "absent"))
    assert missing["cpu_family_model"] is None and missing["cpu_flags"] == []
