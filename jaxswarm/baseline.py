"""The scripted controller on the test layouts: the bar a learned policy must clear."""

import functools

import jax
import numpy as np

from jaxswarm import evaluation
from jaxswarm.envs import CollectiveTransport, EnvParams
from jaxswarm.envs.scripted import scripted_action


def scripted_policy(params: EnvParams):
    return lambda obs, team: scripted_action(obs, params.max_wheel_delta, params.max_wheel_speed)


@functools.lru_cache(maxsize=8)
def _scripted_outcomes(env: CollectiveTransport, params: EnvParams):
    """One compiled evaluation of the scripted controller per environment and params."""
    policy = scripted_policy(params)
    return jax.jit(lambda keys, count: evaluation.outcomes(env, params, policy, keys, count=count))


def evaluate_scripted(
    env: CollectiveTransport,
    params: EnvParams,
    num_episodes: int = 100,
    keys=None,
    capacity: int | None = None,
):
    """-> (success rate in [0, 1], evaluation.Outcome) on the fixed test layouts, or on the
    layouts of `keys` when given. Sets up to `capacity` layouts share one compiled program."""
    keys = evaluation.test_keys(num_episodes) if keys is None else keys
    count = keys.shape[0]
    capacity = count if capacity is None else capacity
    outcome = _scripted_outcomes(env, params)(evaluation.padded(keys, capacity), count)
    outcome = jax.tree.map(lambda x: np.asarray(x)[:count], jax.device_get(outcome))
    return float(np.mean(outcome.success)), outcome
