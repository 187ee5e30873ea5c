"""Where each seed trains: its own device, round robin over `jax.devices()`.

A seed's carry is committed to one device with `jax.sharding.SingleDeviceSharding`; the jitted
chunk then runs where its input lives, and JAX's asynchronous dispatch lets the seeds of one
chunk run on their devices at the same time. Every seed runs the same single-seed program it
runs alone, so its result is bit-identical on any number of devices (tests/jaxswarm/
test_devices.py). On a GPU node, each GPU trains its own seeds; on one CPU there is one device
and nothing changes (XLA_FLAGS=--xla_force_host_platform_device_count=N splits a CPU into N).
"""

import jax
from jax.sharding import SingleDeviceSharding


def seed_devices(num_seeds: int, devices=None) -> list:
    """The device of each of `num_seeds` seeds: seed i on devices[i % len(devices)]."""
    devices = jax.devices() if devices is None else list(devices)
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
