"""Layout replay: new training episodes sometimes replay the start of one that timed out.

Uniform draws give the rare hard layouts (the pockets between cylinders where the 4-cylinder
policies freeze, benchmarks/README.md) as little practice as any other. This is prioritised
level replay (Jiang et al. 2021) in its simplest form: a ring of the reset keys of episodes that
were truncated without reaching the goal (the time limit, or `env.stall_limit` where set), and
each new episode replays one of them with a fixed probability. A key fixes the whole start
(layout, pose, failure ticks), so a replayed episode starts exactly as the failed one did; on the
gate, with the curriculum's opening of the moment. Scoring never replays: it plays the
evaluation sets' own keys.

Keys are kept as their raw data, (..., 2) uint32, so that the state is plain arrays.
"""

import jax
import jax.numpy as jnp
from flax import struct

from jaxswarm.learners import ReplayState, replay_add, replay_init, replay_sample


@struct.dataclass
class LayoutReplay:
    episode_keys: jax.Array  # (E, 2) uint32 the key each environment's current episode started from
    failed: ReplayState  # the keys of episodes that timed out, (K, 2) uint32 rows, a ring


def init(episode_keys: jax.Array, capacity: int) -> LayoutReplay:
    """(E,) typed keys the first episodes started from -> an empty ring of `capacity` slots."""
    data = jax.random.key_data(episode_keys)
    return LayoutReplay(episode_keys=data, failed=replay_init(data[0], capacity))


def remember(replay: LayoutReplay, timed_out: jax.Array) -> LayoutReplay:
    """Writes the start keys of the episodes that timed out ((E,) bool) into the ring, in order.

    At most E slots are written at once; the ring must hold at least E (checked by the config).
    """
    return replay.replace(failed=replay_add(replay.failed, replay.episode_keys, timed_out))


def draw(key: jax.Array, replay: LayoutReplay, fresh: jax.Array, probability: float):
    """(E,) typed fresh keys -> (E,) typed keys for the next episodes: each one, with
    `probability` and once any failure is kept, a kept failure's key chosen uniformly."""
    key_replay, key_slot = jax.random.split(key)
    num_envs = fresh.shape[0]
    replays = jax.random.bernoulli(key_replay, probability, (num_envs,)) & (replay.failed.size > 0)
    kept = replay_sample(key_slot, replay.failed, num_envs)
    chosen = jnp.where(replays[:, None], kept, jax.random.key_data(fresh))
    return jax.random.wrap_key_data(chosen, impl=jax.random.key_impl(fresh))


def started(replay: LayoutReplay, done: jax.Array, keys: jax.Array) -> LayoutReplay:
    """Where `done` ((E,) bool), the new episode's start key ((E,) typed) is the current one."""
    data = jax.random.key_data(keys)
    return replay.replace(episode_keys=jnp.where(done[:, None], data, replay.episode_keys))
