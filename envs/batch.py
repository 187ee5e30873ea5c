"""Many environments at once, with new episodes drawn only where an episode ended.

`jax.vmap(env.step)` draws and observes a fresh episode for every environment on every tick and
keeps it only where the episode ended: `jnp.where` evaluates both sides. Drawing a layout and
casting its 96 rays costs about as much as the tick itself, yet at 4096 environments only a
handful end per tick. `step` here draws new episodes for at most `max_resets` of the ended
environments, gathered by index, and scatters them back. When more end on one tick (for example
all at once at the time limit), it falls back to the dense draw. Either way each environment gets
the episode that its own key gives, so the results are those of `jax.vmap(env.step)`.

Inside another `vmap` (seeds, say) the choice between the ways turns into computing all of
them: a tick then costs the dense draw plus the sparse one (B / 32 of it). The CLI trains seeds
one after another, never vmapped, so the training loop resets through `auto_reset` here.

    keys = jax.random.split(key, num_envs)
    obs, state = batch.reset(env, keys, params)
    obs, state, reward, terminated, truncated, info = batch.step(env, keys, state, action, params)
"""

import jax
import jax.numpy as jnp


def select_rows(mask, new, old):
    """Row b of every leaf from `new` where mask[b], else from `old`: (B,) bool mask, two
    pytrees of the same structure whose leaves share the leading axis B."""

    def select(n, o):
        return jnp.where(jnp.reshape(mask, mask.shape + (1,) * (o.ndim - 1)), n, o)

    return jax.tree.map(select, new, old)


def resolve_max_resets(num_envs: int, max_resets: int | None) -> int:
    """New episodes drawn sparsely per tick; the default, 1/32 of the batch, is far above the
    usual endings per tick (a few per thousand environments)."""
    if max_resets is None:
        return max(1, -(-num_envs // 32))
    if int(max_resets) < 1:
        raise ValueError(f"max_resets={max_resets!r} must be an integer of at least 1")
    return int(max_resets)


def reset(env, keys, params):
    """(B,) keys -> (obs (B, N, 31), state with a leading B axis)."""
    return jax.vmap(env.reset, in_axes=(0, None))(keys, params)


def step(
    env,
    keys,
    state,
    action,
    params,
    max_resets: int | None = None,
    max_contacts: int | None = None,
):
    """`jax.vmap(env.step)` over B environments, drawing new episodes only where one ended.

    Args:
      env: a `CollectiveTransport` (or a subclass, such as the MJX one).
      keys: (B,) one key per environment, as `env.step` takes.
      state: the environments' states, leading axis B. action: (B, N, 2) wheel changes.
      params: `EnvParams`, shared by the batch.
      max_resets: static; ended environments handled sparsely per tick (default: B / 32).
      max_contacts: static; environments whose contacts are solved sparsely (see
        `step_no_reset`).

    Returns:
      what `jax.vmap(env.step)` returns: obs, state, reward, terminated, truncated, info.
    """
    max_resets = resolve_max_resets(action.shape[0], max_resets)
    final_obs, next_state, reward, terminated, truncated, info = step_no_reset(
        env, state, action, params, max_contacts
    )
    obs, next_state, info = auto_reset(
        env, keys, terminated | truncated, final_obs, next_state, info, params, max_resets
    )
    return obs, next_state, reward, terminated, truncated, info


def step_no_reset(env, state, action, params, max_contacts: int | None = None):
    """`jax.vmap(env.step_no_reset)` over B environments, solving contacts only where needed.

    Most ticks of most environments move through free space, where the contact solver's
    iterations shift nothing. Every environment moves with contacts=False first; those that end
    `near_contact` (at most `max_contacts`, B / 32 by default) are gathered and moved again with
    the solver, and their moves replace the first ones. When more are near contact on one tick,
    every environment moves with the solver. The rest of the step runs once, on the moves.
    """
    num_envs = action.shape[0]
    max_contacts = resolve_max_resets(num_envs, max_contacts)

    def step(moved):
        return jax.vmap(env.step_no_reset, in_axes=(0, 0, None, 0))(state, action, params, moved)

    def move(state, action):
        return jax.vmap(env._move, in_axes=(0, 0, None))(state, action, params)

    if not env.sparse_contacts or params.action_repeat != 1 or max_contacts >= num_envs:
        return step(None)
    free = jax.vmap(lambda s, a: env._move(s, a, params, contacts=False))(state, action)
    near = jax.vmap(env.near_contact, in_axes=(0, 0, None))(free[0], free[2], params)

    def sparse(_):
        # Indices of the environments near contact; the unused slots point past the end, dropped.
        (touched,) = jnp.nonzero(near, size=max_contacts, fill_value=num_envs)
        rows = jnp.minimum(touched, num_envs - 1)
        solved = move(jax.tree.map(lambda x: x[rows], state), action[rows])
        return jax.tree.map(lambda f, s: f.at[touched].set(s, mode="drop"), free, solved)

    branches = [lambda _: free, sparse, lambda _: move(state, action)]
    return step(jax.lax.switch(_how_many(jnp.sum(near), max_contacts), branches, None))


def _how_many(count, sparse_limit):
    """The branch of a sparse update: 0 for none, 1 for at most `sparse_limit`, 2 for more."""
    return jnp.where(count == 0, 0, jnp.where(count <= sparse_limit, 1, 2))


def auto_reset(env, keys, done, obs, state, info, params, max_resets: int | None = None):
    """`jax.vmap(env.auto_reset)` over B environments; see `step`. done: (B,) bool."""
    num_envs = done.shape[0]
    max_resets = resolve_max_resets(num_envs, max_resets)

    def dense(_):
        return jax.vmap(env.auto_reset, in_axes=(0, 0, 0, 0, 0, None))(
            keys, done, obs, state, info, params
        )

    def unchanged(_):
        return obs, state, info.replace(team=info.final_team)

    if max_resets >= num_envs:  # a small batch: draw for all of it, but only on ticks that end
        return jax.lax.cond(jnp.any(done), dense, unchanged, None)

    def sparse(_):
        # Indices of the ended environments; the unused slots point past the end and are dropped.
        (ended,) = jnp.nonzero(done, size=max_resets, fill_value=num_envs)
        fresh_obs, fresh_state, fresh_team = jax.vmap(env.new_episode, in_axes=(0, None))(
            keys[jnp.minimum(ended, num_envs - 1)], params
        )

        def put(batch, fresh):
            return batch.at[ended].set(fresh, mode="drop")

        return (
            put(obs, fresh_obs),
            jax.tree.map(put, state, fresh_state),
            info.replace(team=jax.tree.map(put, info.final_team, fresh_team)),
        )

    return jax.lax.switch(_how_many(jnp.sum(done), max_resets), [unchanged, sparse, dense], None)
