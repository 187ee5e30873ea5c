"""The three ways of coordinating: what is appended to each robot's own observation.

- "ic", implicit communication: nothing; robots feel each other only through the payload.
- "gk", global knowledge: for every other robot j, (x_j, y_j, vx_j, vy_j) in the world frame,
  positions / 15 m and velocities / 0.1 m/s, the others taken counter-clockwise from the robot
  itself; a failed robot's values are 0.
- "gsp", global state prediction: the GSP network's predicted heading change (one value).
"""

import jax
import jax.numpy as jnp
import numpy as np

from jaxswarm.envs import OBS_DIM, TeamView
from jaxswarm.envs.batch import select_rows
from jaxswarm.envs.transport import (
    POSITION_SCALE,
    SPEED_SCALE,
    mirror_discrete_action,
    mirror_observation,
)

METHODS = ("ic", "gk", "gsp")


def input_dim(method: str, num_robots: int) -> int:
    """Size of the policy input of one robot."""
    return OBS_DIM + {"ic": 0, "gk": 4 * (num_robots - 1), "gsp": 1}[method]


def _others(num_robots):
    """(N, N-1) static indices: row i lists the other robots counter-clockwise from i.

    Robots grip the payload in index order counter-clockwise, so slot k is, for every robot,
    the one k + 1 places on around the ring: with one shared policy, a slot means the same
    neighbour to every robot (in index order, slot 0 would be robot 0's left neighbour but
    robot 1's right one).
    """
    return np.array(
        [[(i + k) % num_robots for k in range(1, num_robots)] for i in range(num_robots)]
    )


def gk_features(team: TeamView) -> jax.Array:
    """(N, 4(N-1)) the others' world positions and wheel velocities, seen by each robot."""
    num_robots = team.robot_pos.shape[-2]
    per_robot = (
        jnp.concatenate([team.robot_pos / POSITION_SCALE, team.robot_vel / SPEED_SCALE], axis=-1)
        * team.attached[:, None]
    )
    if num_robots == 1:
        return jnp.zeros((1, 0))
    return per_robot[_others(num_robots)].reshape(num_robots, -1)


def policy_input(method: str, obs, team: TeamView, gsp_prediction=None) -> jax.Array:
    """One place that builds every robot's policy input.

    Args:
      method: "ic", "gk" or "gsp".
      obs: (N, 31) the environment's observations.
      team: the `TeamView` of the same state.
      gsp_prediction: () the GSP network's output for this state (method "gsp" only).

    Returns:
      (N, input_dim(method, N)) float32.
    """
    if method == "ic":
        return obs
    if method == "gk":
        return jnp.concatenate([obs, gk_features(team)], axis=-1)
    if method == "gsp":
        column = jnp.broadcast_to(gsp_prediction, (obs.shape[0], 1)).astype(obs.dtype)
        return jnp.concatenate([obs, column], axis=-1)
    raise ValueError(f"method={method!r} is not allowed; choose one of {METHODS}")


MIRRORED = ("ic", "gsp")  # GK's world-frame positions cannot be mirrored from the input alone


def mirror_policy_input(method: str, inputs) -> jax.Array:
    """(..., D) policy inputs -> those of the world mirrored in each robot's heading line
    (`transport.mirror_observation`). GSP's predicted heading change turns the other way.
    GK's positions are in the world frame, and the mirror line runs through the robot, whose
    own world position the input does not hold: GK has no mirror."""
    mirrored = mirror_observation(inputs[..., :OBS_DIM])
    if method == "ic":
        return mirrored
    if method == "gsp":
        return jnp.concatenate([mirrored, -inputs[..., OBS_DIM:]], axis=-1)
    raise ValueError(f"method={method!r} has no mirrored input; allowed {MIRRORED}")


def mirror_at_random(key, batch, method: str, discrete: bool):
    """A batch of `learners.Transition`s (leading axis B) with each one, with probability 1/2,
    replaced by its mirror image: inputs mirrored, the action's left and right wheel changes
    swapped; return, termination and steps unchanged (the rewards are symmetric)."""
    flip = jax.random.bernoulli(key, 0.5, batch.reward.shape)  # (B,)
    action = mirror_discrete_action(batch.action) if discrete else batch.action[..., ::-1]
    mirrored = batch.replace(
        obs=mirror_policy_input(method, batch.obs),
        action=action,
        next_obs=mirror_policy_input(method, batch.next_obs),
    )
    return select_rows(flip, mirrored, batch)
