"""The collective-transport environment of SPEC sections 1 and 2, as pure JAX functions."""

from jaxswarm.envs.layouts import Layout
from jaxswarm.envs.transport import (
    NUM_ACTIONS,
    OBS_DIM,
    CollectiveTransport,
    EnvParams,
    EnvState,
    StepInfo,
    TeamView,
    discrete_to_wheel_delta,
)

PHYSICS = ("planar", "mjx")


def make_transport(num_robots: int = 4, obstacles: str = "2", physics: str = "planar"):
    """The environment with the chosen physics: "planar" (the quasi-static step, the default)
    or "mjx" (MuJoCo MJX dynamics of the same scene, `jaxswarm.envs.mjx_physics`). Both have
    the same observation, reward, termination and reset API."""
    if physics == "planar":
        return CollectiveTransport(num_robots, obstacles)
    if physics == "mjx":
        from jaxswarm.envs.mjx_physics import MjxTransport

        return MjxTransport(num_robots, obstacles)
    raise ValueError(f"physics={physics!r} is not allowed; choose one of {PHYSICS}")


__all__ = [
    "PHYSICS",
    "make_transport",
    "NUM_ACTIONS",
    "OBS_DIM",
    "CollectiveTransport",
    "EnvParams",
    "EnvState",
    "Layout",
    "StepInfo",
    "TeamView",
    "discrete_to_wheel_delta",
]
