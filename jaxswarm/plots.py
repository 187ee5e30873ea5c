"""Pictures written by a run: test trajectories and the learning curve."""

import numpy as np

from jaxswarm.envs.plotting import save_episodes
from jaxswarm.files import save_figure_atomically

# How many episodes a trajectories picture draws.
TRAJECTORIES_DRAWN = 4


def save_trajectories(
    path, result, layouts, params, num=TRAJECTORIES_DRAWN, title=None, names=None
):
    """Writes the first `num` episodes of an EpisodeResult batch to a PNG; `names` (one per
    episode) label them, "test layout i" by default."""
    episodes = []
    for i in range(min(num, len(result.success))):
        length = max(int(result.length[i]), 1)
        layout = jax_tree_index(layouts, i)
        episodes.append(
            dict(
                payload_path=np.asarray(result.payload_path[i][:length]),
                heading_path=np.asarray(result.heading_path[i][:length]),
                robot_path=np.asarray(result.robot_path[i][:length]),
                layout=layout,
                goal=tuple(np.asarray(params.goal)),
                goal_radius=float(params.goal_radius),
                success=bool(result.success[i]),
                title=f"{names[i] if names else f'test layout {i}'}: "
                f"{'reached' if result.success[i] else 'missed'} "
                f"in {length} ticks",
            )
        )
    save_episodes(path, episodes, suptitle=title)


def jax_tree_index(tree, i):
    import jax

    return jax.tree.map(lambda x: np.asarray(x)[i], tree)


def save_learning_curve(path, rows, title=None):
    """rows: metrics.jsonl records with 'tick' and success / return statistics."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    ticks = [r["tick"] for r in rows]
    if rows and "train_success" in rows[0]:
        ax[0].plot(ticks, [r["train_success"] for r in rows], label="training episodes")
    brax_evals = [r for r in rows if "episode_success" in r]
    if brax_evals:  # brax's own evaluations (jaxswarm.brax_train), on fresh random layouts
        ax[0].plot(
            [r["tick"] for r in brax_evals],
            [r["episode_success"] for r in brax_evals],
            "s-",
            label="greedy, brax's evaluation on fresh layouts",
        )
    evals = [r for r in rows if "eval_success" in r]
    if evals:
        ax[0].plot(
            [r["tick"] for r in evals],
            [r["eval_success"] for r in evals],
            "o-",
            label="greedy, 100 test layouts",
        )
    ax[0].set_xlabel("tick")
    ax[0].set_ylabel("success rate")
    ax[0].set_ylim(-0.02, 1.02)
    ax[0].legend(fontsize=8)
    if rows and "mean_reward" in rows[0]:
        ax[1].plot(ticks, [r["mean_reward"] for r in rows])
        ax[1].set_xlabel("tick")
        ax[1].set_ylabel("mean reward per robot-tick")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)
