"""Where each seed trains: its own device, round robin over this process's `jax.local_devices()`.

A seed's carry is committed to one device with `jax.sharding.SingleDeviceSharding`; the jitted
chunk then runs where its input lives, and JAX's asynchronous dispatch lets the seeds of one
chunk run on their devices at the same time. Every seed runs the same single-seed program it
runs alone, so its result is bit-identical on any number of devices (tests/jaxswarm/
test_devices.py). On a GPU node, each GPU trains its own seeds; on one CPU there is one device
and nothing changes (XLA_FLAGS=--xla_force_host_platform_device_count=N splits a CPU into N).


With `--shard-envs` a seed's environments are spread instead: `shard_envs` lays one seed's
carry on a `Mesh` of all the devices, the environment-batched fields (environment states,
observations, team views) split along their leading axis with a `NamedSharding`, everything else
(learner, replay, keys) replicated, and XLA partitions the jitted chunk accordingly.
"""

import platform

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec, SingleDeviceSharding

ENV_AXIS = "envs"

# The vector instruction sets that XLA's CPU code generation chooses among. A program compiled
# for other vector widths may group its floating-point sums differently, so a seed that trains
# bit for bit again on one kind of CPU can train to another policy on another kind.
VECTOR_FLAGS = ("avx512f", "avx512bw", "avx512vl", "avx512_bf16", "avx2", "fma", "avx")


def host_cpu(cpuinfo: str = "/proc/cpuinfo") -> dict:
    """The host CPU as results record it: model, family and model numbers, vector flags.

    A run repeats bit for bit on the same kind of CPU, and on another kind (other vector
    instructions, see VECTOR_FLAGS) it may not, so every eval.json and benchmark record says
    which one it ran on. Without /proc/cpuinfo (not Linux) the model is `platform.processor()`,
    with no family, model or flags.
    """
    try:
        with open(cpuinfo) as f:
            text = f.read()
    except OSError:
        text = ""
    fallback = platform.processor() or platform.machine()
    if not text:
        return {"cpu_model": fallback, "cpu_family_model": None, "cpu_flags": []}
    first = text.split("\n\n")[0]  # every core repeats the same block
    fields = {}
    for line in first.splitlines():
        name, _, value = line.partition(":")
        fields.setdefault(name.strip(), value.strip())
    flags = set(fields.get("flags", "").split())
    return {
        "cpu_model": fields.get("model name", fallback),
        "cpu_family_model": f"{fields.get('cpu family', '?')}/{fields.get('model', '?')}",
        "cpu_flags": [flag for flag in VECTOR_FLAGS if flag in flags],
    }


def seed_devices(num_seeds: int, devices=None) -> list:
    """The device of each of `num_seeds` seeds: seed i on devices[i % len(devices)]."""
    devices = jax.local_devices() if devices is None else list(devices)
    return [devices[i % len(devices)] for i in range(num_seeds)]


def place(carries: list, devices: list) -> list:
    """Each carry committed to its seed's device."""
    return [
        jax.device_put(carry, SingleDeviceSharding(device))
        for carry, device in zip(carries, devices, strict=True)
    ]


def devices_used(carries: list) -> int:
    """How many distinct devices the carries' arrays live on (eval.json's `num_devices`)."""
    return len({device for leaf in jax.tree.leaves(carries) for device in leaf.devices()})


def env_shardings(carry, devices=None):
    """The sharding of every leaf of one seed's TrainCarry for `shard_envs`."""
    devices = jax.local_devices() if devices is None else list(devices)
    mesh = Mesh(np.asarray(devices), (ENV_AXIS,))
    split = NamedSharding(mesh, PartitionSpec(ENV_AXIS))
    whole = NamedSharding(mesh, PartitionSpec())
    shardings = jax.tree.map(lambda _: whole, carry)
    batched = {name: jax.tree.map(lambda _: split, getattr(carry, name))
               for name in ("env_state", "obs", "team")}  # fmt: skip
    return shardings.replace(**batched)


def shard_envs(carries: list, devices=None) -> list:
    """Each seed's carry over all devices, its environments split between them (num_envs must
    be a multiple of the device count)."""
    devices = jax.local_devices() if devices is None else list(devices)
    return [jax.device_put(carry, env_shardings(carry, devices)) for carry in carries]
