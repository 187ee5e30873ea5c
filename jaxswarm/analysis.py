"""Looking inside trained policies: the GSP probe, robot roles, other swarm sizes."""

import json
import os

import jax
import jax.numpy as jnp
import numpy as np

from jaxswarm import evaluation
from jaxswarm.envs import CollectiveTransport
from jaxswarm.files import save_figure_atomically


def load_run(folder, at_init: bool = False):
    """(trainer, carry stacked over seeds, seeds) from a `jaxswarm.run --out` folder.

    With `at_init`, each seed's carry as its run began (`trainer.init` of the seed's key): only
    config.json is read, so a folder without checkpoints will do.
    """
    from jaxswarm import checkpoint
    from jaxswarm.config import TrainConfig
    from jaxswarm.train import make_train

    with open(os.path.join(folder, "config.json")) as f:
        saved = json.load(f)
    config = checkpoint.config_from_dict(TrainConfig, saved["config"])
    seeds = list(range(saved["first_seed"], saved["first_seed"] + saved["seeds"]))
    trainer = make_train(config)
    folder = os.path.join(folder, "checkpoints")
    init = jax.jit(trainer.init)
    carries = [init(jax.random.key(s)) for s in seeds]
    if at_init:
        return trainer, jax.tree.map(lambda *x: jnp.stack(x), *carries), seeds
    try:  # the CLI saves one carry per seed
        carries = checkpoint.restore(folder, carries)
        carry = jax.tree.map(lambda *x: jnp.stack(x), *carries)
    except ValueError:  # runs from before 2026-12-15 saved one carry vmapped over seeds
        template = jax.jit(jax.vmap(trainer.init))(jax.vmap(jax.random.key)(np.asarray(seeds)))
        carry = checkpoint.restore(folder, template)
    return trainer, carry, seeds


def gsp_probe(trainer, carry, num_points=400, amplitude=0.1):
    """The paper's probe of a trained GSP network.

    Robot k's broadcast slot is fed amplitude * (1 + sin((k + 1) t)) / 2 over t in [0, 2 pi]
    (frequency rising with the slot, values within the broadcasts' usual range), first one slot at
    a time with the others 0, then all together.

    Returns:
      t (T,), inputs (N, T), alone (N, T) predictions with only slot k fed, together (T,);
      predictions in radians per tick (the network's output divided by the label scale).
    """
    if trainer.config.method != "gsp":
        raise ValueError(f"the probe needs a GSP run, not method={trainer.config.method!r}")
    from jaxswarm.learners import make_gsp

    num_robots = trainer.config.num_robots
    gsp = make_gsp(trainer.config.gsp, num_robots)
    t = jnp.linspace(0.0, 2 * jnp.pi, num_points)
    inputs = amplitude * (1 + jnp.sin(jnp.arange(1, num_robots + 1)[:, None] * t[None])) / 2
    scale = trainer.config.gsp_label_scale
    alone = jnp.stack(
        [
            gsp.predict(carry.gsp, jnp.zeros((num_points, num_robots)).at[:, k].set(inputs[k]))
            for k in range(num_robots)
        ]
    )
    together = gsp.predict(carry.gsp, inputs.T)
    return tuple(np.asarray(x) for x in (t, inputs, alone / scale, together / scale))


def save_probe_plot(path, probe, title=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, inputs, alone, together = probe
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for k in range(inputs.shape[0]):
        top.plot(t, inputs[k], label=f"P{k + 1}")
        bottom.plot(t, alone[k], label=f"only P{k + 1}")
    bottom.plot(t, together, "k", lw=2, label="all together")
    top.set_ylabel("broadcast fed")
    bottom.set_ylabel("predicted heading change (rad/tick)")
    bottom.set_xlabel("t")
    top.legend(fontsize=7, ncol=4)
    bottom.legend(fontsize=7, ncol=3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)


def goal_facing_robots(result):
    """(episodes, T) index of the robot on the goal side of the ring, every tick of every episode.

    The paper saw the aggregate turn at the start so that one robot leads; this says which, and
    whether it stays the same robot as the episode goes on.
    """
    goal = np.array([4.5, 0.0])
    robots = np.asarray(result.robot_path)  # (E, T, N, 2)
    payload = np.asarray(result.payload_path)  # (E, T, 2)
    to_goal = goal - payload
    to_goal /= np.maximum(np.linalg.norm(to_goal, axis=-1, keepdims=True), 1e-9)
    along = np.einsum("etnk,etk->etn", robots - payload[..., None, :], to_goal)
    return np.argmax(along, axis=-1)


def goal_facing_robot(result, tick=300):
    """(episodes,) index of the robot on the goal side of the ring at `tick` of each episode."""
    return goal_facing_robots(result)[:, tick]


def leader_share(result, every=50):
    """ticks (K,), share (K, N): of the episodes still running at each tick, the fraction whose
    goal-facing robot is robot k (rows sum to 1 while any episode runs, else 0)."""
    leaders = goal_facing_robots(result)  # (E, T)
    num_robots = np.asarray(result.robot_path).shape[-2]
    ticks = np.arange(0, leaders.shape[1], every)
    running = ticks[None, :] < np.asarray(result.length)[:, None]  # (E, K)
    onehot = leaders[:, ticks, None] == np.arange(num_robots)  # (E, K, N)
    counts = np.sum(onehot & running[..., None], axis=0)
    share = counts / np.maximum(np.sum(running, axis=0), 1)[:, None]
    return ticks, share


def failure_distances(result, goal=(4.5, 0.0), goal_radius=2.0):
    """(failures,) how far outside the goal circle (m) each failed episode's payload ended.

    Every failure is a timeout (episodes end only at the goal or the time limit); a small
    distance means the aggregate was on its way but too slow, a large one that it was stuck.
    """
    length = np.asarray(result.length)
    path = np.asarray(result.payload_path)
    final = path[np.arange(len(length)), np.maximum(length - 1, 0)]
    outside = np.linalg.norm(final - np.asarray(goal), axis=-1) - goal_radius
    return outside[~np.asarray(result.success)]


def evaluate_with_robots(trainer, carry, num_robots, keys=None):
    """A policy trained with N robots, run on aggregates of `num_robots` (IC and GSP; GK
    refuses another N): `jaxswarm.eval.evaluate_policy` on the training obstacles."""
    from jaxswarm.eval import evaluate_policy

    config = trainer.config
    env = CollectiveTransport(num_robots, config.obstacles)
    params = env.check_params(config.env)
    keys = evaluation.test_keys() if keys is None else keys
    return evaluate_policy(trainer, carry, env, params, keys)
