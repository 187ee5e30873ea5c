"""The evaluation protocol of SPEC section 5: 100 fixed test layouts, success within the limit.

Test layouts come from TEST_SEED through a key path no training run uses (training keys are split
from `jax.random.key(seed)`; test keys are folded with TEST_STREAM first), so every policy, whatever
its training seed, faces the same 100 layouts and never trains on them.
"""

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxswarm.envs import CollectiveTransport, EnvParams, TeamView

# Two-sided 95% Student-t quantiles for 1..30 degrees of freedom (then the normal's 1.96 is close).
_T975 = (
    12.706,
    4.303,
    3.182,
    2.776,
    2.571,
    2.447,
    2.365,
    2.306,
    2.262,
    2.228,
    2.201,
    2.179,
    2.160,
    2.145,
    2.131,
    2.120,
    2.110,
    2.101,
    2.093,
    2.086,
    2.080,
    2.074,
    2.069,
    2.064,
    2.060,
    2.056,
    2.052,
    2.048,
    2.045,
    2.042,
)
TEST_SEED = 20230622
TEST_STREAM = 0x7E57
NUM_TEST_EPISODES = 100

# policy(obs (N, 31), team) -> wheel changes (N, 2); deterministic at evaluation.
Policy = Callable[[jax.Array, TeamView], jax.Array]


def test_keys(num_episodes: int = NUM_TEST_EPISODES) -> jax.Array:
    """The fixed reset keys of the test layouts, (num_episodes,) typed keys."""
    return jax.random.split(
        jax.random.fold_in(jax.random.key(TEST_SEED), TEST_STREAM), num_episodes
    )


@struct.dataclass
class EpisodeResult:
    success: jax.Array  # () bool, the payload reached the goal within the limit
    length: jax.Array  # () int32, ticks until the end
    payload_path: jax.Array  # (T, 2) payload centre per tick (frozen after the end)
    heading_path: jax.Array  # (T,) aggregate orientation per tick
    robot_path: jax.Array  # (T, N, 2)


def run_episode(env: CollectiveTransport, params: EnvParams, policy: Policy, key) -> EpisodeResult:
    """One episode from the layout of `key`, the policy acting until the end (no auto-reset)."""
    obs, state = env.reset(key, params)
    team = env.team_view(state, params)

    def tick(carry, _):
        obs, state, team, finished, success, length = carry
        action = policy(obs, team)
        stepped = env.step_no_reset(state, action, params)
        next_obs, next_state, _, terminated, truncated, info = stepped
        # Once the episode has ended everything stays frozen until the scan's last tick.
        freeze = lambda new, old: jax.tree.map(lambda a, b: jnp.where(finished, b, a), new, old)
        obs, state, team = freeze((next_obs, next_state, info.final_team), (obs, state, team))
        success = success | (terminated & ~finished)
        length = length + (~finished).astype(jnp.int32)
        finished = finished | terminated | truncated
        return (obs, state, team, finished, success, length), (
            state.payload_pos,
            state.payload_angle,
            state.robot_pos,
        )

    init = (obs, state, team, jnp.array(False), jnp.array(False), jnp.zeros((), jnp.int32))
    (_, _, _, _, success, length), (path, heading, robots) = jax.lax.scan(
        tick, init, None, length=int(params.max_steps)
    )
    return EpisodeResult(success, length, path, heading, robots)


def evaluate(env, params, policy: Policy, keys=None) -> EpisodeResult:
    """Runs every test layout in one batch: -> EpisodeResult with a leading episode axis."""
    keys = test_keys() if keys is None else keys
    return jax.vmap(lambda k: run_episode(env, params, policy, k))(keys)


def success_interval(per_seed_rates) -> tuple[float, float, float]:
    """Mean success over seeds with a 95% Student-t interval: -> (mean, low, high)."""
    rates = np.asarray(per_seed_rates, dtype=np.float64)
    mean = float(rates.mean())
    if rates.size < 2:
        return mean, mean, mean
    half = _T975[min(rates.size - 1, len(_T975)) - 1] * rates.std(ddof=1) / np.sqrt(rates.size)
    return mean, max(0.0, mean - half), min(1.0, mean + half)
