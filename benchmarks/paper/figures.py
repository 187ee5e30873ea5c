"""The grid's figures: the learning curves drawn from the cell records (cheap, redrawn with
every report), and the plots of the checkpoint analyses (benchmarks.paper.analyses).

Adding a figure: a `save_*` function here, a line in FIGURE_CAPTIONS, and a call from
`make_record_figures` (from the records) or from `analyses.make_figures` (from checkpoints).
"""

import os

import numpy as np

from benchmarks.paper.cells import (
    ALGOS,
    OBSTACLE_SETS,
    ablation_records,
    cell,
    gk_comparison_cell,
    table2_cell,
)
from jaxswarm.files import save_figure_atomically

FIGURES_DIR = os.path.join("docs", "figures")
# The same colour for a method in every panel and figure, whichever cells have been run.
METHOD_COLOURS = {"IC": "C0", "ic": "C0", "GSP": "C1", "gsp": "C1", "GK": "C2"}

FIGURE_CAPTIONS = (
    ("curves_td3_ic_gk_gsp.png", "TD3 with IC, GK and GSP: test success during training"),
    ("time_to_learn_2.png", "Time to learn: 2-cylinder cells, success against wall-clock"),
    ("curves_table1_2.png", "Table I, 2 cylinders: test success during training"),
    ("curves_table1_4.png", "Table I, 4 cylinders: test success during training"),
    ("curves_table1_gate.png", "Table I, gate: test success during training"),
    ("curves_table2.png", "Table II, TD3 with 8 robots and failures: test success during training"),
    (
        "curves_reward.png",
        "Earlier grid: TD3 on 2 cylinders, the paper's reward beside the push one",
    ),
    ("curves_ablation.png", "Earlier grid: TD3-IC, 4 cylinders, one of TD3's additions taken away"),
    ("gsp_probe.png", "The GSP probe: sine sweeps into each robot's slot, alone and together"),
    ("trajectories_2.png", "TD3-GSP trajectories, 2 cylinders, heading strokes along them"),
    ("trajectories_gate.png", "TD3-GSP trajectories, gate"),
    ("roles.png", "Which robot faces the goal, per seed, IC and GSP"),
    ("table2_failures.png", "Table II cells: test success against the number of failures"),
)


def existing_figures(directory=FIGURES_DIR):
    return [(n, c) for n, c in FIGURE_CAPTIONS if os.path.isfile(os.path.join(directory, n))]


def save_roles_plot(path, shares_by_method):
    """Per method (seed 0): the share of running test episodes led by each robot, over ticks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(shares_by_method)
    fig, axes = plt.subplots(1, len(methods), figsize=(4.5 * len(methods), 3.2), squeeze=False)
    for ax, method in zip(axes[0], methods, strict=True):
        ticks = np.asarray(shares_by_method[method]["ticks"])
        share = np.asarray(shares_by_method[method]["per_seed"][0])  # (K, N)
        for k in range(share.shape[1]):
            ax.plot(ticks, 100 * share[:, k], marker=".", label=f"robot {k}")  # one tick shows
        ax.set_ylim(0, 100)
        ax.set_xlabel("tick of the test episode")
        ax.set_ylabel("episodes where it faces the goal (%)")
        ax.set_title(f"{method}, seed {shares_by_method[method]['seeds'][0]}", fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle("roles: which robot leads, over the 100 test episodes", fontsize=9)
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)


def save_failures_plot(path, by_obstacles):
    """Per obstacle set: test success against the robots drawn to fail, a line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = list(by_obstacles)
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 3.2), squeeze=False)
    for ax, panel in zip(axes[0], panels, strict=True):
        for method, groups in by_obstacles[panel].items():
            counts = sorted(groups, key=int)
            rates = [100 * np.mean(groups[k]["per_seed"]) for k in counts]
            ax.plot(
                [int(k) for k in counts],
                rates,
                marker="o",
                label=method,
                color=METHOD_COLOURS.get(method),
            )
        ax.set_ylim(-3, 103)
        ax.set_xlabel("robots drawn to fail in the test layout")
        ax.set_ylabel("test success (%), mean of seeds")
        ax.set_title(f"obstacles {panel}", fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle("Table II cells: success against the number of failures, 8 robots", fontsize=9)
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)


def save_time_to_learn_plot(path, records_by_label, title):
    """Greedy test success (mean over the cell's seeds) against the wall time of training them
    together: the time a user waits, on the machine the cells ran on."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for label, record in records_by_label.items():
        points = [p for p in record.get("curve") or [] if p["wall_s"] is not None]
        if points:
            minutes = [p["wall_s"] / 60 for p in points]
            rates = [100 * np.mean(p["per_seed"]) for p in points]
            ax.plot(minutes, rates, marker="o", ms=3, label=label)
    ax.set_ylim(-3, 103)
    seeds = sorted({len(r["per_seed"]) for r in records_by_label.values()})
    ax.set_xlabel(
        f"minutes of training ({' or '.join(map(str, seeds))} seeds together, 2 CPU cores)"
    )
    ax.set_ylabel("test success (%), mean of seeds")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)


def save_curves_plot(path, records_by_label, title):
    """Greedy test success against training ticks, mean over seeds with the seeds' range shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = list(records_by_label)
    # One panel gets more width than its share, for the figure's title and a legend of many lines.
    width = max(4.2 * len(panels), 6.5)
    fig, axes = plt.subplots(1, len(panels), figsize=(width, 3.2), squeeze=False)
    for ax, panel in zip(axes[0], panels, strict=True):
        for label, record in records_by_label[panel].items():
            curve = record.get("curve") or []
            if not curve:
                continue
            ticks = np.array([p["tick"] for p in curve])
            rates = 100 * np.array([p["per_seed"] for p in curve])
            # markers: a curve of a single evaluation is still drawn
            (line,) = ax.plot(
                ticks, rates.mean(axis=1), marker=".", label=label, color=METHOD_COLOURS.get(label)
            )
            ax.fill_between(
                ticks,
                rates.min(axis=1),
                rates.max(axis=1),
                alpha=0.15,
                lw=0,
                color=line.get_color(),
            )
        ax.set_ylim(-3, 103)
        ax.xaxis.set_major_formatter(lambda x, _: f"{x / 1000:g}k")
        ax.set_xlabel("training ticks (32 environments each)")
        ax.set_ylabel("test success (%)")
        ax.set_title(panel, fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)


def make_record_figures(results, figures=FIGURES_DIR, earlier=None):
    """The learning-curve figures, drawn from the cell records alone (no checkpoint, no JAX):
    cheap enough to redraw with every report, so they follow the grid as it fills. The reward
    and ablation figures are the earlier grid's questions: drawn from `earlier` when given."""
    os.makedirs(figures, exist_ok=True)
    beyond = results if earlier is None else earlier

    def found(panels, min_lines):
        """`panels` without the cells not yet run, and without the panels left with fewer than
        `min_lines` curves (a comparison with one side missing is not drawn)."""
        kept = {p: {k: v for k, v in d.items() if v} for p, d in panels.items()}
        return {p: d for p, d in kept.items() if len(d) >= min_lines}

    methods = ("ic", "gk", "gsp")
    curve_figures = {
        "curves_td3_ic_gk_gsp.png": (
            "TD3: IC, GK and GSP, 4 robots",
            {
                f"obstacles {o}": {
                    m.upper(): results.get(gk_comparison_cell(m, o)["name"]) for m in methods
                }
                for o in OBSTACLE_SETS
            },
            1,
        ),
        "curves_table2.png": (
            "Table II: TD3, 8 robots with failures",
            {
                f"obstacles {o}": {
                    m.upper(): results.get(table2_cell(m, o)["name"]) for m in methods
                }
                for o in ("2", "4")
            },
            1,
        ),
        "curves_reward.png": (
            "TD3, 2 cylinders: the paper's reward beside the push reward",
            {
                f"TD3-{m.upper()}": {
                    "push reward": beyond.get(cell("table1", "td3", m, "2")["name"]),
                    "paper reward": beyond.get(
                        cell("reward", "td3", m, "2", extra={"env.reward": "paper"})["name"]
                    ),
                }
                for m in ("ic", "gsp")
            },
            2,
        ),
    }
    curve_figures["curves_ablation.png"] = (
        "TD3-IC, 4 cylinders: one of TD3's additions to DDPG taken away",
        {"IC, obstacles 4": dict(ablation_records(beyond))},
        3,
    )
    for o in OBSTACLE_SETS:
        curve_figures[f"curves_table1_{o}.png"] = (
            f"Table I cells, obstacles {o}: IC against GSP per algorithm",
            {
                a.upper(): {
                    m.upper(): results.get(cell("table1", a, m, o)["name"]) for m in ("ic", "gsp")
                }
                for a in ALGOS
            },
            1,
        )
    for name, (title, panels, min_lines) in curve_figures.items():
        panels = found(panels, min_lines)
        path = os.path.join(figures, name)
        if panels:
            save_curves_plot(path, panels, title)
        elif os.path.exists(path):  # drawn from cells no longer in the records: not current
            os.remove(path)

    two = {
        f"{a.upper()}-{m.upper()}": results.get(cell("table1", a, m, "2")["name"])
        for a in ALGOS
        for m in ("ic", "gsp")
    }
    two = {k: v for k, v in two.items() if v}
    if two:
        save_time_to_learn_plot(
            os.path.join(figures, "time_to_learn_2.png"),
            two,
            "Table I cells, 2 cylinders: success against wall-clock",
        )
