"""The evaluation protocol of SPEC section 5: fixed layout sets, success within the limit.

Three sets, each from its own seed through a key path no training run uses (training keys are
split from `jax.random.key(seed)`; layout keys are folded with a stream constant first), so every
policy, whatever its training seed, faces the same layouts and never trains on them:
- TEST, the paper's 100 test layouts;
- TEST_1000, 1000 more from another seed, reported beside them: one seed's score on 100 layouts
  carries about +-3 points of sampling noise, on 1000 about +-1;
- VALIDATION, for choosing a setting (a lever, a preset); never reported as a score;
- SELECTION, on which a run chooses its own checkpoint (TrainConfig.select_every), kept apart
  from VALIDATION so that a run's validation score is not inflated by its own choice.
"""

import dataclasses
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


@dataclasses.dataclass(frozen=True)
class LayoutSet:
    """A fixed set of reset keys: `size` layouts drawn from `seed` along `stream`."""

    name: str
    seed: int
    stream: int
    size: int


TEST = LayoutSet("test", TEST_SEED, TEST_STREAM, NUM_TEST_EPISODES)
TEST_1000 = LayoutSet("test_1000", 20261215, 0x7E58, 1000)
VALIDATION = LayoutSet("validation", 20261216, 0x7A11, 1000)
SELECTION = LayoutSet("selection", 20261217, 0x5E1E, 1000)

# policy(obs (N, 31), team) -> wheel changes (N, 2); deterministic at evaluation.
Policy = Callable[[jax.Array, TeamView], jax.Array]
# policy(key, obs (N, 31), team) -> wheel changes (N, 2): acting with exploration noise.
StochasticPolicy = Callable[[jax.Array, jax.Array, TeamView], jax.Array]


def layout_keys(layouts: LayoutSet, num_episodes: int | None = None) -> jax.Array:
    """The set's reset keys, (num_episodes,) typed keys; `num_episodes` defaults to its size.

    Another count draws another set of that many layouts from the same seed (tests ask for a
    few); only the default is the set that results report.
    """
    num_episodes = layouts.size if num_episodes is None else num_episodes
    return jax.random.split(
        jax.random.fold_in(jax.random.key(layouts.seed), layouts.stream), num_episodes
    )


def test_keys(num_episodes: int = NUM_TEST_EPISODES) -> jax.Array:
    """The fixed reset keys of the paper's test layouts, (num_episodes,) typed keys."""
    return layout_keys(TEST, num_episodes)


@struct.dataclass
class EpisodeResult:
    success: jax.Array  # () bool, the payload reached the goal within the limit
    length: jax.Array  # () int32, ticks until the end
    payload_path: jax.Array  # (T, 2) payload centre per tick (frozen after the end)
    heading_path: jax.Array  # (T,) aggregate orientation per tick
    robot_path: jax.Array  # (T, N, 2)


def run_episode(
    env: CollectiveTransport, params: EnvParams, policy, key, stochastic: bool = False
) -> EpisodeResult:
    """One episode from the layout of `key`, the policy acting until the end (no auto-reset).

    A `stochastic` policy takes a key first (StochasticPolicy); its keys come from a stream of
    `key` that the layout does not use, so the layout is the same as a greedy policy's.
    """
    obs, state = env.reset(key, params)
    team = env.team_view(state, params)
    acting_keys = jax.random.fold_in(key, 0xAC7)

    def tick(carry, t):
        obs, state, team, finished, success, length = carry
        if stochastic:
            action = policy(jax.random.fold_in(acting_keys, t), obs, team)
        else:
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
        tick, init, jnp.arange(int(params.max_steps))
    )
    return EpisodeResult(success, length, path, heading, robots)


def evaluate(env, params, policy, keys=None, stochastic: bool = False) -> EpisodeResult:
    """Runs every test layout in one batch: -> EpisodeResult with a leading episode axis."""
    keys = test_keys() if keys is None else keys
    return jax.vmap(lambda k: run_episode(env, params, policy, k, stochastic))(keys)


def t975(dof: int) -> float:
    """The two-sided 95% quantile of Student's t with `dof` degrees of freedom (dof >= 1)."""
    return _T975[min(dof, len(_T975)) - 1]


def success_interval(per_seed_rates) -> tuple[float, float, float]:
    """Mean success over seeds with a 95% Student-t interval: -> (mean, low, high)."""
    rates = np.asarray(per_seed_rates, dtype=np.float64)
    mean = float(rates.mean())
    if rates.size < 2:
        return mean, mean, mean
    half = t975(rates.size - 1) * rates.std(ddof=1) / np.sqrt(rates.size)
    return mean, max(0.0, mean - half), min(1.0, mean + half)
