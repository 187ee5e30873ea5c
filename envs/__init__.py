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

__all__ = [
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
