"""The paper's figures, and the analyses beyond its tables, from the grid's trained cells.

    python -m benchmarks.paper --figures

Reads finished cells' JSON and, for the probe, trajectories, roles and swarm-size transfer, their
run folders' last checkpoints (benchmarks/results/paper/<cell>/, kept on the machine that trained
them); writes docs/figures/*.png and benchmarks/results/paper_analysis.json, which the results
document reads. Cells that have not been run are skipped, so this can be rerun as the grid fills.
"""

import json
import os

import jax
import numpy as np

from jaxswarm import analysis, evaluation, plots
from jaxswarm.files import save_figure_atomically

FIGURES = os.path.join("docs", "figures")
ANALYSIS = os.path.join("benchmarks", "results", "paper_analysis.json")
TRANSFER_SIZES = (3, 4, 5, 6, 8)
# Trained cells the analyses read: TD3 on 2 cylinders (the paper's probe and roles), TD3-GSP on
# the gate (its trajectories).
IC_2 = "table1-td3-ic-2-n4"
GSP_2 = "table1-td3-gsp-2-n4"
GSP_GATE = "table1-td3-gsp-gate-n4"
# The same colour for a method in every panel and figure, whichever cells have been run.
METHOD_COLOURS = {"IC": "C0", "ic": "C0", "GSP": "C1", "gsp": "C1", "GK": "C2"}


def evaluate_seeds(trainer, carry, num_robots=None, keys=None):
    """EpisodeResult (seeds, episodes, ...) of every seed's greedy policy on the test layouts."""
    num_robots = trainer.config.num_robots if num_robots is None else num_robots
    keys = evaluation.test_keys() if keys is None else keys

    def one_seed(c):
        return analysis.evaluate_with_robots(trainer, c, num_robots, keys)

    return jax.device_get(jax.jit(jax.vmap(one_seed))(carry))


def _interval(rates):
    mean, low, high = evaluation.success_interval(rates)
    return {"per_seed": list(map(float, rates)), "success_rate": mean, "ci95": [low, high]}


def transfer(trainer, carry, sizes=TRANSFER_SIZES):
    """Success of a policy trained with N robots, run with each of `sizes` robots."""
    return {
        str(n): _interval(np.mean(evaluate_seeds(trainer, carry, n).success, axis=-1))
        for n in sizes
    }


def roles(result, tick=300):
    """counts (seeds, N): how often each robot is the one facing the goal at `tick`, per seed."""
    seeds, num_robots = result.success.shape[0], result.robot_path.shape[-2]
    tick = min(tick, result.robot_path.shape[2] - 1)  # short test episodes end earlier
    counts = np.zeros((seeds, num_robots), int)
    for s in range(seeds):
        leader = analysis.goal_facing_robot(jax.tree.map(lambda x, s=s: x[s], result), tick)
        counts[s] = np.bincount(leader, minlength=num_robots)
    return counts


def probe_impact(trainer, carry, seeds):
    """Per seed, the spread (std over the sweep) of the prediction when one slot alone is fed:
    the paper's reading of which robots' broadcasts move the prediction most."""
    impact, probes = [], []
    for i in range(len(seeds)):
        probe = analysis.gsp_probe(trainer, jax.tree.map(lambda x, i=i: x[i], carry))
        probes.append(probe)
        impact.append(np.std(probe[2], axis=-1).tolist())
    return impact, probes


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


def failure_summary(result, seeds, params):
    """Per seed: failures, how many ended within 1 m of the goal circle, median length of a
    success."""
    rows = []
    for s in range(len(seeds)):
        one = jax.tree.map(lambda x, s=s: x[s], result)
        outside = analysis.failure_distances(
            one, tuple(np.asarray(params.goal)), params.goal_radius
        )
        lengths = np.asarray(one.length)[np.asarray(one.success)]
        rows.append(
            {
                "seed": seeds[s],
                "failures": int(outside.size),
                "within_1m": int(np.sum(outside < 1.0)),
                "median_success_ticks": float(np.median(lengths)) if lengths.size else None,
                "time_limit": int(params.max_steps),
            }
        )
    return rows


def success_by_failures(result, fail_tick, never):
    """Test success grouped by how many robots the layout draws to fail, per seed.

    The draw belongs to the layout, not to the policy (failure ticks are uniform up to the
    cap, so some fall after an episode has ended): the groups are the same for every policy.
    -> {k: {"episodes", "per_seed"}} for each count k that occurs.
    """
    drawn = np.sum(np.asarray(fail_tick) != never, axis=-1)  # (episodes,)
    success = np.asarray(result.success, dtype=float)  # (seeds, episodes)
    return {
        str(k): {
            "episodes": int(np.sum(drawn == k)),
            "per_seed": success[:, drawn == k].mean(axis=1).tolist(),
        }
        for k in np.unique(drawn)
    }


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


def layout_fail_ticks(env, params, keys=None):
    """(episodes, N) failure ticks of the test layouts, drawn at reset from each layout's key."""
    keys = evaluation.test_keys() if keys is None else keys
    return jax.vmap(lambda k: env.reset(k, params)[1].fail_tick)(keys)


def _table2_failures(root, report):
    """Success by number of failures for every finished Table II cell, into `report`."""
    from benchmarks.paper import table2_cell
    from jaxswarm.envs import layouts

    for obstacles in ("2", "4"):
        for method in ("ic", "gk", "gsp"):
            folder = _run_folder(root, table2_cell(method, obstacles)["name"])
            if folder is None:
                continue
            trainer, carry, seeds = analysis.load_run(folder)
            params = trainer.env.check_params(trainer.config.env)
            fail_tick = layout_fail_ticks(trainer.env, params)
            groups = success_by_failures(evaluate_seeds(trainer, carry), fail_tick, layouts.NEVER)
            report.setdefault("table2_failures", {}).setdefault(obstacles, {})[method.upper()] = (
                groups
            )


def _leader_shares(result, seeds):
    per_seed = []
    for s in range(len(seeds)):
        ticks, share = analysis.leader_share(jax.tree.map(lambda x, s=s: x[s], result))
        per_seed.append(share.tolist())
    return {"ticks": ticks.tolist(), "seeds": seeds, "per_seed": per_seed}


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


def _policy_analyses(report, method, trainer, carry, seeds, sizes):
    """Roles, how failures end and swarm-size transfer of one TD3 cell, into `report`; returns
    its test EpisodeResult (seeds, episodes, ...)."""
    result = evaluate_seeds(trainer, carry)
    params = trainer.env.check_params(trainer.config.env)
    report.setdefault("roles", {})[method] = roles(result).tolist()
    report.setdefault("leader_share", {})[method] = _leader_shares(result, seeds)
    report.setdefault("failures", {})[f"TD3-{method}"] = failure_summary(result, seeds, params)
    report.setdefault("transfer", {})[f"TD3-{method}"] = transfer(trainer, carry, sizes)
    return result


def _run_folder(root, name):
    folder = os.path.join(root, name)
    done = os.path.isfile(os.path.join(root, name + ".json"))
    return folder if done and os.path.isdir(os.path.join(folder, "checkpoints")) else None


def make_record_figures(results, figures=FIGURES):
    """The learning-curve figures, drawn from the cell records alone (no checkpoint, no JAX):
    cheap enough to redraw with every report, so they follow the grid as it fills."""
    from benchmarks.paper import (
        ALGOS,
        OBSTACLE_SETS,
        ablation_records,
        cell,
        gk_comparison_cell,
        table2_cell,
    )

    os.makedirs(figures, exist_ok=True)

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
                    "push reward": results.get(cell("table1", "td3", m, "2")["name"]),
                    "paper reward": results.get(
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
        {"IC, obstacles 4": dict(ablation_records(results))},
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
        if panels:
            save_curves_plot(os.path.join(figures, name), panels, title)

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


def make_figures(results, root, figures=FIGURES, analysis_path=ANALYSIS, sizes=TRANSFER_SIZES):
    """Writes every figure and analysis whose cells are finished; returns the analysis dict."""
    make_record_figures(results, figures)
    try:
        with open(analysis_path) as f:
            report = json.load(f)
    except (OSError, ValueError):
        report = {}

    folder = _run_folder(root, GSP_2)
    if folder:
        trainer, carry, seeds = analysis.load_run(folder)
        impact, probes = probe_impact(trainer, carry, seeds)
        analysis.save_probe_plot(
            os.path.join(figures, "gsp_probe.png"),
            probes[0],
            title=f"GSP probe, TD3-GSP on 2 cylinders, seed {seeds[0]}",
        )
        report["probe_impact"] = {"cell": GSP_2, "seeds": seeds, "per_seed": impact}
        result = _policy_analyses(report, "GSP", trainer, carry, seeds, sizes)
        _save_trajectories(os.path.join(figures, "trajectories_2.png"), trainer, result, seeds)
    folder = _run_folder(root, IC_2)
    if folder:
        trainer, carry, seeds = analysis.load_run(folder)
        _policy_analyses(report, "IC", trainer, carry, seeds, sizes)
    if report.get("leader_share"):
        save_roles_plot(os.path.join(figures, "roles.png"), report["leader_share"])
    folder = _run_folder(root, GSP_GATE)
    if folder:
        trainer, carry, seeds = analysis.load_run(folder)
        result = evaluate_seeds(trainer, carry)
        _save_trajectories(os.path.join(figures, "trajectories_gate.png"), trainer, result, seeds)
    _table2_failures(root, report)
    if report.get("table2_failures"):
        save_failures_plot(os.path.join(figures, "table2_failures.png"), report["table2_failures"])

    os.makedirs(os.path.dirname(analysis_path), exist_ok=True)
    tmp = analysis_path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(report, f, indent=2)
    os.replace(tmp, analysis_path)
    return report


def _save_trajectories(path, trainer, result, seeds):
    config = trainer.config
    params = trainer.env.check_params(config.env)
    keys = evaluation.test_keys()
    layouts = jax.vmap(lambda k: trainer.env.reset(k, params)[1].layout)(keys)
    plots.save_trajectories(
        path,
        jax.tree.map(lambda x: x[0], result),
        layouts,
        params,
        title=f"{config.algo.upper()}-{config.method.upper()}, obstacles {config.obstacles}, "
        f"seed {seeds[0]}: first 4 test layouts, the aggregate's heading every 60 ticks",
    )
