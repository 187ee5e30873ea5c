"""The task as a `brax.envs.Env`: one centralised policy (CTCE) sees all robots, drives all wheels.

Observation, (N * 31,) float32: every robot's own observation (`jaxswarm.envs.transport`), robot
  after robot. Action, (N * 2,) float32 in [-1, 1]: every robot's (left, right) wheel change as a
  fraction of `max_wheel_delta`, which is what brax's tanh-squashed policies emit.
Reward: the team's mean of the robots' rewards. done: the payload reached the goal (a terminal
  state). The time limit is brax's `EpisodeWrapper` (episode_length = params.max_steps), which
  reports it as `info["truncation"]`, so that brax's trainers bootstrap through it.
metrics: "success" is 1 on the tick the payload arrives, so its episode sum (brax's wrappers sum
  metrics over an episode) is the episode's success.

brax's own `AutoResetWrapper` restarts an environment from the state it was first reset to: every
episode of one environment would see one layout. `wrap_for_training` therefore ends in
`RedrawingAutoReset`, which draws a new layout from a key carried in `info`, as
`CollectiveTransport.step` does. Its signature is the one brax's trainers call (`wrap_env_fn`).
"""

import contextlib
import io

import jax
import jax.numpy as jnp
import numpy as np


def _device_put_replicated(tree, devices):
    """One copy of every leaf per device, stacked on a new leading axis sharded over them."""
    mesh = jax.sharding.Mesh(np.asarray(devices), ("replica",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("replica"))
    return jax.tree.map(
        lambda leaf: jax.device_put(jnp.stack([jnp.asarray(leaf)] * len(devices)), sharding), tree
    )


@contextlib.contextmanager
def quietly():
    """Imports inside it print nothing (mujoco.mjx prints a line when warp is missing)."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def import_brax():
    """brax's modules, imported without the line that mujoco.mjx prints when warp is missing.

    brax 0.14.2's trainers call `jax.device_put_replicated`, which jax 0.10 removed (reported
    upstream as google/brax#671); where it is missing we supply the replacement that JAX's pmap
    migration guide describes: a stack over devices with a NamedSharding.
    """
    try:
        jax.device_put_replicated  # noqa: B018
    except AttributeError:
        jax.device_put_replicated = _device_put_replicated
    with quietly():
        import brax.envs.base
        import brax.envs.wrappers.training
    return brax.envs.base, brax.envs.wrappers.training


_base, _training = import_brax()

from jaxswarm.envs.batch import select_rows  # noqa: E402
from jaxswarm.envs.transport import CollectiveTransport, EnvParams  # noqa: E402

RESET_KEY = "reset_key"  # info entry: the key of the next layout this environment draws


class BraxTransport(_base.Env):
    """CollectiveTransport with a flat observation and action, for brax's trainers."""

    def __init__(self, num_robots: int = 4, obstacles: str = "2", params: EnvParams | None = None):
        self.transport = CollectiveTransport(num_robots, obstacles)
        self.params = self.transport.check_params(params or EnvParams())

    @property
    def num_robots(self) -> int:
        return self.transport.num_robots

    @property
    def observation_size(self) -> int:
        return self.num_robots * self.transport.obs_dim

    @property
    def action_size(self) -> int:
        return self.num_robots * 2

    @property
    def backend(self) -> str:
        return "jaxswarm"  # the planar quasi-static step, not one of brax's pipelines

    def wheel_delta(self, action):
        """(N * 2,) action in [-1, 1] -> (N, 2) wheel changes in cm/s per tick."""
        return jnp.reshape(action, (self.num_robots, 2)) * self.params.max_wheel_delta

    def reset(self, rng: jax.Array) -> "_base.State":
        obs, state = self.transport.reset(rng, self.params)
        zero = jnp.zeros(())
        return _base.State(
            pipeline_state=state,
            obs=obs.reshape(-1),
            reward=zero,
            done=zero,
            metrics={"success": zero},
        )

    def step(self, state: "_base.State", action: jax.Array) -> "_base.State":
        obs, next_state, reward, terminated, _, _ = self.transport.step_no_reset(
            state.pipeline_state, self.wheel_delta(action), self.params
        )
        success = terminated.astype(jnp.float32)
        return state.replace(
            pipeline_state=next_state,
            obs=obs.reshape(-1),
            reward=jnp.mean(reward),
            done=success,
            # Wrappers may have added metrics of their own (brax's EvalWrapper adds "reward").
            metrics={**state.metrics, "success": success},
        )


class RedrawingAutoReset(_training.Wrapper):
    """brax's auto-reset, but each new episode draws a new layout (see the module docstring).

    Wraps a batched environment (after brax's VmapWrapper and EpisodeWrapper): `reset` takes
    one key per environment, (B, 2) or (B,) typed, and keeps a key per environment in `info`.
    """

    def reset(self, rng: jax.Array) -> "_base.State":
        keys = jax.vmap(jax.random.split)(rng)
        state = self.env.reset(keys[:, 0])
        state.info[RESET_KEY] = keys[:, 1]
        return state

    def step(self, state: "_base.State", action: jax.Array) -> "_base.State":
        # Where the last tick ended an episode, its step count starts again (as brax's own).
        state.info["steps"] = jnp.where(state.done, 0, state.info["steps"])
        state = state.replace(done=jnp.zeros_like(state.done))
        state = self.env.step(state, action)
        keys = jax.vmap(jax.random.split)(state.info[RESET_KEY])
        fresh = self.env.reset(keys[:, 0])
        pipeline_state = select_rows(state.done, fresh.pipeline_state, state.pipeline_state)
        obs = select_rows(state.done, fresh.obs, state.obs)
        state.info[RESET_KEY] = keys[:, 1]
        return state.replace(pipeline_state=pipeline_state, obs=obs)


def wrap_for_training(env, episode_length=None, action_repeat=1, randomization_fn=None):
    """brax's training wrappers (vmap, episode) with `RedrawingAutoReset` as the auto-reset.

    The signature is brax's `envs.training.wrap`, so it goes to a trainer as `wrap_env_fn`.
    """
    if randomization_fn is not None:
        raise ValueError("randomization_fn is not supported: layouts are drawn at every reset")
    if episode_length is None:
        episode_length = int(env.params.max_steps)
    env = _training.VmapWrapper(env)
    env = _training.EpisodeWrapper(env, episode_length, action_repeat)
    return RedrawingAutoReset(env)
