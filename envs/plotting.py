"""Trajectory pictures: arena, obstacles, goal, the payload's path with the aggregate's heading."""

import numpy as np

from jaxswarm.envs import geometry as geo
from jaxswarm.files import save_figure_atomically


def plot_episode(
    ax,
    payload_path,
    heading_path,
    layout,
    robot_path=None,
    goal=(4.5, 0.0),
    goal_radius=2.0,
    heading_every=60,
    success=None,
    title=None,
):
    """Draws one episode on a matplotlib axis.

    Args:
      ax: matplotlib Axes.
      payload_path: (T, 2) payload centres.
      heading_path: (T,) aggregate orientation, radians (drawn as short black strokes).
      layout: the episode's `Layout` (NumPy-convertible leaves).
      robot_path: optional (T, N, 2) robot centres; the first and last are drawn.
      heading_every: ticks between heading strokes.
      success: optional bool for the path colour (green reached, red did not).
    """
    from matplotlib import patches

    payload_path = np.asarray(payload_path)
    heading_path = np.asarray(heading_path)
    hx, hy = np.asarray(geo.ARENA_HALF_EXTENT)
    ax.add_patch(patches.Rectangle((-hx, -hy), 2 * hx, 2 * hy, fill=False, lw=2, color="k"))
    ax.add_patch(patches.Circle(goal, goal_radius, color="tab:green", alpha=0.15))
    for centre in np.asarray(layout.cylinders):
        ax.add_patch(patches.Circle(centre, geo.CYLINDER_RADIUS, color="0.4"))
    for lo, hi in zip(np.asarray(layout.gate_lo), np.asarray(layout.gate_hi), strict=True):
        if np.all(hi > lo):
            ax.add_patch(patches.Rectangle(lo, *(hi - lo), color="0.4"))
    colour = "tab:blue" if success is None else ("tab:green" if success else "tab:red")
    ax.plot(payload_path[:, 0], payload_path[:, 1], color=colour, lw=1.5)
    stroke = 0.5
    for t in range(0, len(payload_path), heading_every):
        x, y = payload_path[t]
        a = heading_path[t]
        ax.plot([x, x + stroke * np.cos(a)], [y, y + stroke * np.sin(a)], color="k", lw=0.8)
    ax.add_patch(patches.Circle(payload_path[0], geo.PAYLOAD_RADIUS, fill=False, color=colour))
    ax.add_patch(patches.Circle(payload_path[-1], geo.PAYLOAD_RADIUS, fill=False, color=colour))
    if robot_path is not None:
        robot_path = np.asarray(robot_path)
        for t in (0, len(robot_path) - 1):
            for j, p in enumerate(robot_path[t]):
                ax.add_patch(patches.Circle(p, geo.ROBOT_RADIUS, color=f"C{j % 10}"))
    ax.set_xlim(-hx - 0.3, hx + 0.3)
    ax.set_ylim(-hy - 0.3, hy + 0.3)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=8)


def save_episodes(path, episodes, columns=2, suptitle=None):
    """Writes a grid of episodes to a PNG; `episodes` is a list of `plot_episode` keyword dicts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = (len(episodes) + columns - 1) // columns
    fig, axes = plt.subplots(rows, columns, figsize=(6 * columns, 3.2 * rows), squeeze=False)
    for ax, episode in zip(axes.flat, episodes, strict=False):
        plot_episode(ax, **episode)
    for ax in list(axes.flat)[len(episodes) :]:
        ax.axis("off")
    if suptitle:
        fig.suptitle(suptitle)
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)
