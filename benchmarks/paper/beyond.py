"""Beyond the paper: one centralised policy (brax's PPO, CTCE) and the MJX physics backend.

Their records live outside the grid's folder (benchmarks.ctce and benchmarks.sim_to_sim write
them); this module loads them and renders their tables, for docs/RESULTS.md and the READMEs.
"""

import json
import os

from benchmarks.paper.records import fmt

CTCE_ROOT = os.path.join("benchmarks", "results", "ctce")
SIM_TO_SIM_ROOT = os.path.join("benchmarks", "results", "sim_to_sim")
# The A-CTDE cells each CTCE cell stands beside: the CLI's algorithm, fixed in advance.
ACTDE_REFERENCE = ("dqn", ("ic", "gsp"))
_OBSTACLE_WORDS = {"0": "no obstacles", "2": "2 cylinders", "4": "4 cylinders", "gate": "the gate"}


def _load(root):
    records = {}
    if not os.path.isdir(root):
        return records
    for name in sorted(os.listdir(root)):
        if name.endswith(".json"):
            with open(os.path.join(root, name)) as f:
                records[name[: -len(".json")]] = json.load(f)
    return records


def load_ctce(root=CTCE_ROOT):
    """{cell name: record} of the finished CTCE cells (benchmarks.ctce)."""
    return _load(root)


def load_sim_to_sim(root=SIM_TO_SIM_ROOT):
    """{grid cell name: record} of the policies evaluated under MJX (benchmarks.sim_to_sim)."""
    return _load(root)


def _per_seed(values):
    return " / ".join(f"{100 * v:.0f}" for v in values) + "%"


def ctce_lines(ctce, grid):
    """The CTCE cells beside the grid's DQN-IC and DQN-GSP cells on the same obstacles."""
    if not ctce:
        return ["No CTCE cell has finished yet: `python -m benchmarks.ctce` runs them."]
    algo, methods = ACTDE_REFERENCE
    lines = [
        "| obstacles | CTCE, brax PPO: per seed | mean [interval] | 1000 layouts "
        + "".join(f"| A-CTDE {algo.upper()}-{m.upper()} | 1000 layouts " for m in methods)
        + "| scripted | CTCE training (min) |",
        "|---|---|---|---" + "|---|---" * len(methods) + "|---|---|",
    ]
    for r in ctce.values():
        row = (
            f"| {_OBSTACLE_WORDS[r['obstacles']]} | {_per_seed(r['per_seed'].values())} | "
            f"{fmt(r)} | {fmt(r, '_1000')} "
        )
        for m in methods:
            reference = grid.get(f"table1-{algo}-{m}-{r['obstacles']}-n{r['robots']}")
            row += f"| {fmt(reference)} | {fmt(reference, '_1000')} "
        lines.append(
            row + f"| {100 * r['scripted_success_rate']:.0f}% | {r['train_wall_s'] / 60:.1f} |"
        )
    lines += ["", "Intervals: 95 percent, Student-t over seeds. Commands:", ""]
    lines += [f"- {n}: `{r['command']}`" for n, r in ctce.items()]
    return lines


def sim_to_sim_lines(records, grid=None):
    """Policies trained on the planar step, scored on the same layouts under MJX; with the grid's
    records, a row of policies the grid has trained again since says so."""
    if not records:
        return ["No policy has been evaluated under MJX yet: `python -m benchmarks.sim_to_sim`."]
    # Policies the grid has trained again since: their planar scores are not the grid record's.
    grid = grid or {}
    earlier = {
        n
        for n, r in records.items()
        if n in grid and grid[n].get("per_seed") != r["planar_per_seed"]
    }
    lines = [
        "| cell | obstacles | planar: per seed | mean | MJX: per seed | mean [interval] "
        "| scripted, planar | scripted, MJX |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in records.items():
        mjx = {"success_rate": r["mjx_success_rate"], "ci95": r["mjx_ci95"]}
        mark = " (earlier policies)" if name in earlier else ""
        lines.append(
            f"| {r['algo'].upper()}-{r['method'].upper()}{mark} "
            f"| {_OBSTACLE_WORDS[r['obstacles']]} "
            f"| {_per_seed(r['planar_per_seed'].values())} | {100 * r['planar_success_rate']:.0f}%"
            f" | {_per_seed(r['mjx_per_seed'].values())} | {fmt(mjx)} "
            f"| {100 * r['planar_scripted_success_rate']:.0f}% "
            f"| {100 * r['mjx_scripted_success_rate']:.0f}% |"
        )
    settings = next(iter(records.values()))["mjx_settings"]
    lines += [
        "",
        "On the paper's 100 test layouts, every seed's final policy (intervals: 95 percent, "
        "Student-t over seeds); MJX settings "
        + ", ".join(f"{k} {v}" for k, v in settings.items())
        + ". Commands (`benchmarks/results/sim_to_sim/<cell>.json` holds each):",
        "",
    ] + [f"- {n}: `{r['command']}`" for n, r in records.items()]
    if earlier:
        lines += [
            "",
            'A row marked "(earlier policies)" scored policies of an earlier training of its cell: '
            "the grid has trained the cell again since, so its planar column is those policies' "
            "own score, not the grid record's. To score the new ones, move the record to "
            "`benchmarks/results/sim_to_sim_superseded/` and run "
            "`python -m benchmarks.sim_to_sim`.",
        ]
    return lines


def beyond_section(grid, ctce, sim_to_sim):
    """docs/RESULTS.md's part beyond the paper (empty when neither has a record)."""
    if not (ctce or sim_to_sim):
        return []
    return [
        "",
        "## Beyond the paper: one centralised policy, and MuJoCo physics",
        "",
        "CTCE: brax's own PPO trains one policy that sees all 4 robots' observations and drives",
        "all 8 wheels (`python -m jaxswarm.run --algo brax-ppo`), in the strong preset's",
        "environment, 3 seeds. Beside it, the grid's DQN cells, whose policy each robot runs on",
        "its own observation:",
        "",
        *ctce_lines(ctce, grid),
        "",
        "Sim-to-sim: the grid's policies, trained on the quasi-static planar step, on the same",
        "test layouts stepped by MuJoCo MJX (`envs/mjx_physics.py`: rigid bodies, wheel-drive",
        "forces, soft contacts):",
        "",
        *sim_to_sim_lines(sim_to_sim, grid),
    ]
