"""The scripted controller on the test layouts: the bar a learned policy must clear."""

import jax
import numpy as np

from jaxswarm import evaluation
from jaxswarm.envs import CollectiveTransport, EnvParams
from jaxswarm.envs.scripted import scripted_action


def scripted_policy(params: EnvParams):
    return lambda obs, team: scripted_action(obs, params.max_wheel_delta, params.max_wheel_speed)


def evaluate_scripted(
    env: CollectiveTransport, params: EnvParams, num_episodes: int = 100, keys=None
):
    """-> (success rate in [0, 1], EpisodeResult batch) on the fixed test layouts, or on the
    layouts of `keys` when given."""
    policy = scripted_policy(params)
    keys = evaluation.test_keys(num_episodes) if keys is None else keys
    result = jax.jit(lambda keys: evaluation.evaluate(env, params, policy, keys))(keys)
    return float(np.mean(np.asarray(result.success))), result
