"""Stuck starts: new training episodes sometimes begin where an earlier one got stuck.

Most 4-cylinder failures end with the payload pressed still against cylinders
(benchmarks/README.md), and a policy meets that pocket only at the end of a long episode, once.
Layout replay (`jaxswarm.layout_replay`) starts the failed layout again from its beginning, so the
team must drive into the pocket before it can practise leaving it. Here the state the episode was
cut short in is kept instead (a ring of `EnvState`s of episodes truncated without reaching the
goal: with `env.stall_limit`, after that many still ticks), and a new episode starts there with a
fixed probability: same pose, layout and wheel speeds, its clock and stall count at 0
(`CollectiveTransport.episode_from`). Scoring never starts stuck: it plays the evaluation sets'
own layouts from their starts.
"""

import jax
import jax.numpy as jnp
from flax import struct

from jaxswarm.envs.batch import select_rows
from jaxswarm.learners import ReplayState, replay_add, replay_init, replay_sample


@struct.dataclass
class StuckStarts:
    kept: ReplayState  # EnvState rows of episodes truncated short of the goal, a ring of K


def init(states, capacity: int) -> StuckStarts:
    """States with a leading (E,) axis (the first episodes) -> an empty ring of `capacity`."""
    return StuckStarts(kept=replay_init(jax.tree.map(lambda x: x[0], states), capacity))


def remember(starts: StuckStarts, states, truncated: jax.Array) -> StuckStarts:
    """Keeps the (E,) states whose episodes were truncated ((E,) bool) this tick, in order.

    At most E slots are written at once; the ring must hold at least E (checked by the config).
    """
    return starts.replace(kept=replay_add(starts.kept, states, truncated))


def draw(key, starts: StuckStarts, done, fresh, episode_from, probability: float):
    """Where `done` ((E,) bool) and with `probability`, once any stuck state is kept, the new
    episode `fresh` (obs, state, team view, each with a leading (E,) axis) is replaced by
    `episode_from(state)` of a kept state chosen uniformly. Returns the (obs, state, team view)."""
    key_which, key_slot = jax.random.split(key)
    num_envs = done.shape[0]
    restart = done & jax.random.bernoulli(key_which, probability, (num_envs,))
    restart = restart & (starts.kept.size > 0)

    def restarted(_):
        kept = replay_sample(key_slot, starts.kept, num_envs)
        return select_rows(restart, jax.vmap(episode_from)(kept), fresh)

    # Episodes end on few ticks: the kept states are observed only on those.
    return jax.lax.cond(jnp.any(restart), restarted, lambda _: fresh, None)
