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

from jaxswarm.envs import CollectiveTransport, EnvParams, Layout, TeamView
from jaxswarm.envs.batch import select_rows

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
    # (T, 2) payload centre per tick (frozen after the end); with params.action_repeat each
    # step's end stands for all of its ticks
    payload_path: jax.Array
    heading_path: jax.Array  # (T,) aggregate orientation per tick
    robot_path: jax.Array  # (T, N, 2)
    # The layout the episode was played on, for its picture: drawing it from the key again
    # outside jit would compile each of a reset's two hundred operations on its own.
    layout: Layout


def scoring_params(params: EnvParams) -> EnvParams:
    """The params a score plays with: a training run's stall cut (EnvParams.stall_limit) never
    shortens a scored episode, whose only limit is the time limit. A score reads no reward, so
    the reward's route is the straight one: the shortest path's would draw its graph with every
    layout (EnvState.route_graph), on most ticks of a scoring, for nothing."""
    return params.replace(stall_limit=0, progress_route="straight")


def run_episode(
    env: CollectiveTransport, params: EnvParams, policy, key, stochastic: bool = False
) -> EpisodeResult:
    """One episode from the layout of `key`, the policy acting until the end (no auto-reset).

    A `stochastic` policy takes a key first (StochasticPolicy); its keys come from a stream of
    `key` that the layout does not use, so the layout is the same as a greedy policy's.
    """
    params = scoring_params(params)
    obs, state = env.reset(key, params)
    layout = state.layout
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
        length = jnp.where(finished, length, next_state.time)  # ticks, whatever the repeat
        finished = finished | terminated | truncated
        return (obs, state, team, finished, success, length), (
            state.payload_pos,
            state.payload_angle,
            state.robot_pos,
        )

    init = (obs, state, team, jnp.array(False), jnp.array(False), jnp.zeros((), jnp.int32))
    repeat, max_steps = params.action_repeat, int(params.max_steps)
    steps = -(-max_steps // repeat)  # enough to reach the limit
    (_, _, _, _, success, length), paths = jax.lax.scan(tick, init, jnp.arange(steps))
    if repeat > 1:  # one row per tick, each step's end held over its ticks, so `length` indexes
        paths = jax.tree.map(lambda p: jnp.repeat(p, repeat, axis=0)[:max_steps], paths)
    return EpisodeResult(success, length, *paths, layout=layout)


def evaluate(env, params, policy, keys=None, stochastic: bool = False) -> EpisodeResult:
    """Runs every test layout in one batch: -> EpisodeResult with a leading episode axis.

    Every episode runs the whole time limit, frozen once it has ended, so that its paths can be
    drawn; `outcomes` gives the same success and length for a fraction of the work.
    """
    keys = test_keys() if keys is None else keys
    return jax.vmap(lambda k: run_episode(env, params, policy, k, stochastic))(keys)


@struct.dataclass
class Outcome:
    success: jax.Array  # (E,) bool, the payload reached the goal within the limit
    length: jax.Array  # (E,) int32, ticks until the end


# Episodes in play at once in `outcomes`: enough rows to keep a CPU's matrix products efficient,
# few enough that the episodes still running near the end do not drag many finished ones along.
OUTCOME_SLOTS = 64


def outcomes(
    env: CollectiveTransport,
    params: EnvParams,
    policy,
    keys=None,
    stochastic: bool = False,
    slots: int = OUTCOME_SLOTS,
    count=None,
) -> Outcome:
    """Success and length of every layout of `keys`, as `evaluate` gives them, from a queue.

    `slots` episodes are in play at once; when one ends, the next layout takes its slot, and the
    loop stops when the last episode ends. `evaluate` instead steps every episode for the whole
    time limit: an episode that succeeds in 300 ticks of 2500 wastes the rest, so a good policy's
    score costs several times less here. Each episode sees the same layout, acting keys and
    steps as in `run_episode`; which slot it runs in does not change its arithmetic.

    Only the first `count` layouts are played (all by default; it may be traced): sets of any
    size up to len(keys) then share one compiled program (see `padded`). The outcomes past
    `count` are False and 0.
    """
    keys = test_keys() if keys is None else keys
    params = scoring_params(params)
    capacity = keys.shape[0]
    num_episodes = capacity if count is None else jnp.asarray(count, jnp.int32)
    slots = max(1, min(slots, capacity))
    max_steps = int(params.max_steps)
    acting_keys = jax.vmap(lambda k: jax.random.fold_in(k, 0xAC7))(keys)

    def layout(episode):
        """(slots,) index into `keys` of each slot's episode: idle slots replay the last one."""
        return jnp.minimum(episode, num_episodes - 1)

    def begin(episode):
        """The first observation, state and team of each slot's episode (slots,)."""
        obs, state = jax.vmap(lambda k: env.reset(k, params))(keys[layout(episode)])
        return obs, state, jax.vmap(lambda s: env.team_view(s, params))(state)

    def act(episode, t, obs, team):
        if stochastic:
            key = jax.vmap(jax.random.fold_in)(acting_keys[layout(episode)], t)
            return jax.vmap(policy)(key, obs, team)
        return jax.vmap(policy)(obs, team)

    def playing(carry):
        return jnp.any(carry[0] < num_episodes)

    def tick(carry):
        episode, t, obs, state, team, next_episode, success, length = carry
        action = act(episode, t, obs, team)
        stepped = jax.vmap(lambda s, a: env.step_no_reset(s, a, params))(state, action)
        obs, state, _, terminated, truncated, info = stepped
        team = info.final_team
        t = t + 1
        ended = (terminated | truncated | (state.time >= max_steps)) & (episode < num_episodes)
        # Ended episodes write their outcome; the others write out of bounds, which is dropped.
        slot_of = jnp.where(ended, episode, capacity)
        success = success.at[slot_of].set(terminated, mode="drop")
        length = length.at[slot_of].set(state.time, mode="drop")  # ticks, whatever the repeat
        # The ended slots take the next layouts in order (past the last: idle, never written).
        rank = jnp.cumsum(ended) - 1
        episode = jnp.where(ended, next_episode + rank, episode)
        next_episode = next_episode + jnp.sum(ended)

        def refill(obs, state, team):
            return select_rows(ended, begin(episode), (obs, state, team))

        obs, state, team = jax.lax.cond(jnp.any(ended), refill, lambda *x: x, obs, state, team)
        t = jnp.where(ended, 0, t)
        return episode, t, obs, state, team, next_episode, success, length

    # Slots beyond `count` start idle.
    episode = jnp.where(jnp.arange(slots) < num_episodes, jnp.arange(slots), capacity)
    episode = episode.astype(jnp.int32)
    obs, state, team = begin(episode)
    init = (
        episode,
        jnp.zeros(slots, jnp.int32),
        obs,
        state,
        team,
        jnp.minimum(slots, num_episodes).astype(jnp.int32),
        jnp.zeros(capacity, bool),
        jnp.zeros(capacity, jnp.int32),
    )
    *_, success, length = jax.lax.while_loop(playing, tick, init)
    return Outcome(success, length)


def padded(keys: jax.Array, capacity: int) -> jax.Array:
    """`keys` (n,) extended to (capacity,) by repeating the last, for `outcomes(count=n)`: the
    test, selection and 1000-layout sets then run through one compiled evaluation."""
    if keys.shape[0] > capacity:
        raise ValueError(f"{keys.shape[0]} layouts do not fit a capacity of {capacity}")
    return keys[jnp.minimum(jnp.arange(capacity), keys.shape[0] - 1)]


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
