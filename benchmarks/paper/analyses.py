"""The analyses beyond the paper's tables, from the grid's trained checkpoints.

    python -m benchmarks.paper --figures

Reads finished cells' JSON and, for the probe, trajectories, roles and swarm-size transfer, their
run folders' last checkpoints (benchmarks/results/paper/<cell>/, kept on the machine that trained
them); writes docs/figures/*.png (drawn by benchmarks.paper.figures) and
benchmarks/results/paper_analysis.json, which the report reads. Cells that have not been run are
skipped, so this can be rerun as the grid fills.
"""

import os

import jax
import numpy as np

from benchmarks.paper import figures as draw
from benchmarks.paper.cells import table2_cell
from benchmarks.paper.records import ANALYSIS
from jaxswarm import analysis, evaluation, plots
from jaxswarm.files import write_json_atomically

TRANSFER_SIZES = (3, 4, 5, 6, 8)
# Trained cells the analyses read: TD3 on 2 cylinders (the paper's probe and roles), TD3-GSP on
# the gate (its trajectories).
IC_2 = "table1-td3-ic-2-n4"
GSP_2 = "table1-td3-gsp-2-n4"
GSP_GATE = "table1-td3-gsp-gate-n4"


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


def layout_fail_ticks(env, params, keys=None):
    """(episodes, N) failure ticks of the test layouts, drawn at reset from each layout's key."""
    keys = evaluation.test_keys() if keys is None else keys
    return jax.vmap(lambda k: env.reset(k, params)[1].fail_tick)(keys)


def _table2_failures(root, report):
    """Success by number of failures for every finished Table II cell, into `report`."""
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


def make_figures(
    results, root, figures=draw.FIGURES_DIR, analysis_path=ANALYSIS, sizes=TRANSFER_SIZES
):
    """Writes every figure and analysis whose cells are finished; returns the analysis dict.
    The analysis file is written afresh: what it held before came from other checkpoints."""
    draw.make_record_figures(results, figures)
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
        draw.save_roles_plot(os.path.join(figures, "roles.png"), report["leader_share"])
    folder = _run_folder(root, GSP_GATE)
    if folder:
        trainer, carry, seeds = analysis.load_run(folder)
        result = evaluate_seeds(trainer, carry)
        _save_trajectories(os.path.join(figures, "trajectories_gate.png"), trainer, result, seeds)
    _table2_failures(root, report)
    if report.get("table2_failures"):
        draw.save_failures_plot(
            os.path.join(figures, "table2_failures.png"), report["table2_failures"]
        )

    presets = sorted({r.get("preset", "fast") for r in results.values()})
    report["source"] = f"the TD3 cells in `{root}/` ({' and '.join(presets)} preset)"
    write_json_atomically(analysis_path, report)
    return report


def _save_trajectories(path, trainer, result, seeds):
    config = trainer.config
    params = trainer.env.check_params(config.env)
    first_seed = jax.tree.map(lambda x: x[0], result)
    plots.save_trajectories(
        path,
        first_seed,
        first_seed.layout,
        params,
        title=f"{config.algo.upper()}-{config.method.upper()}, obstacles {config.obstacles}, "
        f"seed {seeds[0]}: first 4 test layouts, the aggregate's heading every 60 ticks",
    )
