"""The paper's experiments as a resumable grid, and docs/RESULTS.md generated from its results.

    python -m benchmarks.paper --list                  # the cells and the estimated cost
    python -m benchmarks.paper [PART ...]              # run parts: table1 gk table2 beyond
    python -m benchmarks.paper --report                # regenerate docs/RESULTS.md only
                                                       # (and the READMEs' generated blocks)

Each cell trains `--seeds` seeds (`python -m jaxswarm.run --seeds`) with the fast preset, evaluates
every seed on the same 100 test layouts, and writes benchmarks/results/paper/<cell>.json
(config, seeds, per-seed success, interval, training time, versions) atomically: a cell whose JSON
exists is skipped; a cell interrupted half-way resumes from its run folder's last checkpoint.
"""

import argparse
import fnmatch
import json
import os
import time

import numpy as np

from benchmarks.common import environment_record
from jaxswarm import files
from jaxswarm.files import write_json_atomically

ROOT = os.path.join("benchmarks", "results", "paper")
RESULTS_MD = os.path.join("docs", "RESULTS.md")
# Cells trained before a fix that changed what they measure, kept for comparison (never redone).
SUPERSEDED = os.path.join("benchmarks", "results", "paper_superseded")
# Cells run at a budget the grid no longer uses, kept as the reason it changed (Table II's).
SHORT_BUDGET = os.path.join("benchmarks", "results", "paper_short_budget")
SUPERSEDED_WHY = (
    "trained before the fixes of 2026-12-14: TD3's actor learning rate stopped halfway through "
    "its anneal (0.55 of the start, not 0.1), GK listed the others in index order rather than "
    "counter-clockwise from each robot, and Table II's failure draw was not yet the paper's"
)

# SPEC section 6.
PAPER_TABLE1 = {
    ("2", "dqn", "ic"): 73,
    ("2", "dqn", "gsp"): 86,
    ("2", "ddqn", "ic"): 90,
    ("2", "ddqn", "gsp"): 94,
    ("2", "ddpg", "ic"): 91,
    ("2", "ddpg", "gsp"): 94,
    ("2", "td3", "ic"): 91,
    ("2", "td3", "gsp"): 97,
    ("4", "dqn", "ic"): 56,
    ("4", "dqn", "gsp"): 84,
    ("4", "ddqn", "ic"): 81,
    ("4", "ddqn", "gsp"): 82,
    ("4", "ddpg", "ic"): 86,
    ("4", "ddpg", "gsp"): 87,
    ("4", "td3", "ic"): 82,
    ("4", "td3", "gsp"): 85,
    ("gate", "dqn", "ic"): 72,
    ("gate", "dqn", "gsp"): 73,
    ("gate", "ddqn", "ic"): 74,
    ("gate", "ddqn", "gsp"): 80,
    ("gate", "ddpg", "ic"): 77,
    ("gate", "ddpg", "gsp"): 80,
    ("gate", "td3", "ic"): 76,
    ("gate", "td3", "gsp"): 84,
}
PAPER_TABLE2 = {
    ("2", "ic"): 83,
    ("2", "gk"): 89,
    ("2", "gsp"): 95,
    ("4", "ic"): 67,
    ("4", "gk"): 79,
    ("4", "gsp"): 81,
}
ALGOS = ("dqn", "ddqn", "ddpg", "td3")
OBSTACLE_SETS = ("2", "4", "gate")
# Seconds per training tick of one 32-environment seed on the 2-core machine, from the grid's own
# cells (3 seeds, 36k ticks: TD3 811 s, DQN 251 s, compile and evaluations included). 8 robots
# cost no more than 4 (TD3-IC, 8 robots with failures: 703 s): the updates dominate, not the env.
SECONDS_PER_TICK = {"dqn": 0.002, "ddqn": 0.002, "ddpg": 0.007, "td3": 0.008}
# Table II's cells (8 robots, failures) train this many times the grid's budget: at the grid's
# own budget TD3-IC learned too little there to compare methods (RESULTS.md, Table II).
TABLE2_BUDGET = 2
# `jaxswarm.run --seeds` trains seeds one after another through one compiled program: each seed
# costs a whole seed's training, only the compile is shared. (SECONDS_PER_TICK above came from
# cells whose 3 seeds were vmapped, at 0.85 of a seed each beyond the first.)
SEED_COST = 1.0
EVAL_EVERY_CHUNKS = 3  # 3 chunks of 2000 ticks


def cell(
    part, algo, method, obstacles, robots=4, failures=False, extra=None, budget=1, preset="fast"
):
    """One grid cell; `budget` multiplies the grid's training ticks for it."""
    name = f"{part}-{algo}-{method}-{obstacles}-n{robots}" + ("-fail" if failures else "")
    if extra:
        name += "-" + "-".join(f"{k.split('.')[-1]}{v}" for k, v in sorted(extra.items()))
    return {
        "name": name,
        "part": part,
        "algo": algo,
        "method": method,
        "obstacles": obstacles,
        "robots": robots,
        "failures": failures,
        "extra": extra or {},
        "budget": budget,
        "preset": preset,
    }


# TD3 trails DDPG most on 4 cylinders with IC (Table I); each ablation cell takes away one of
# the three things TD3 adds to DDPG, to find which one costs it here.
TD3_ABLATIONS = {
    "policy delay 1": {"td3.policy_delay": 1},
    "one critic": {"td3.twin_critics": False},
    "no target smoothing": {"td3.target_smoothing": False},
}


def grid():
    cells = []
    for obstacles in OBSTACLE_SETS:
        for algo in ALGOS:
            for method in ("ic", "gsp"):
                cells.append(cell("table1", algo, method, obstacles))
        cells.append(cell("gk", "td3", "gk", obstacles))
    for obstacles in ("2", "4"):
        for method in ("ic", "gk", "gsp"):
            cells.append(table2_cell(method, obstacles))
    cells.append(cell("beyond", "td3", "gsp", "2", extra={"gsp.mode": "mse"}))
    # The paper's own reward beside the push reward the grid uses (only the reward differs).
    for method in ("ic", "gsp"):
        cells.append(cell("reward", "td3", method, "2", extra={"env.reward": "paper"}))
    cells += [cell("ablation", "td3", "ic", "4", extra=extra) for extra in TD3_ABLATIONS.values()]
    return cells


def gk_comparison_cell(method, obstacles):
    """The GK comparison's TD3 cell: GK has its own part, IC and GSP are Table I's cells."""
    return cell("gk" if method == "gk" else "table1", "td3", method, obstacles)


def ablation_records(results):
    """(label, record or None) from TD3 through each ablation to DDPG, all IC on 4 cylinders."""
    rows = [("TD3", results.get(cell("table1", "td3", "ic", "4")["name"]))]
    rows += [
        (label, results.get(cell("ablation", "td3", "ic", "4", extra=extra)["name"]))
        for label, extra in TD3_ABLATIONS.items()
    ]
    return rows + [("DDPG", results.get(cell("table1", "ddpg", "ic", "4")["name"]))]


def table2_cell(method, obstacles):
    return cell("table2", "td3", method, obstacles, 8, True, budget=TABLE2_BUDGET)


def cell_ticks(c, ticks):
    """The training ticks of cell c when the grid's budget is `ticks`."""
    return ticks * c.get("budget", 1)


PARTS = ("table1", "gk", "table2", "beyond", "reward", "ablation")


def select(cells, patterns):
    """Cells named by part ("table1") or by a shell pattern on the cell name ("*-td3-*-2-*"),
    in the order the patterns are given (so the most wanted cells can be run first)."""
    chosen = []
    for pattern in patterns:
        matched = [
            c
            for c in cells
            if (c["part"] == pattern or fnmatch.fnmatchcase(c["name"], pattern)) and c not in chosen
        ]
        if not matched and pattern not in PARTS:
            raise ValueError(f"{pattern!r} names no part ({', '.join(PARTS)}) and no cell")
        chosen += matched
    return chosen


def estimate_seconds(c, ticks, seeds):
    per_seed = SECONDS_PER_TICK[c["algo"]] * cell_ticks(c, ticks)
    return per_seed * (1 + SEED_COST * (seeds - 1)) + 60.0  # + compile and evaluation


def cell_path(c, root=ROOT):
    return os.path.join(root, c["name"] + ".json")


def is_done(c, root=ROOT):
    """A cell is done when its JSON parses and holds per-seed results; anything else is redone."""
    try:
        with open(cell_path(c, root)) as f:
            record = json.load(f)
        return bool(record.get("per_seed")) and "success_rate" in record
    except (OSError, ValueError):
        return False


def write_atomically(path, record):
    write_json_atomically(path, record)


def training_wall_s(rows, last_session_s):
    """Wall time of a run over all its sessions: `wall_s` in metrics.jsonl restarts at 0 when a
    run resumes, so each session's last value is summed; the last session counts in full
    (`last_session_s`, eval.json's figure, includes the final evaluation)."""
    finished, previous = 0.0, 0.0
    for row in rows:
        if row["wall_s"] < previous:  # a resumed session began
            finished += previous
        previous = row["wall_s"]
    return finished + last_session_s


def cell_argv(c, ticks, seeds, out):
    """The `jaxswarm.run` arguments that train cell c from scratch."""
    argv = [
        "--algo",
        c["algo"],
        "--method",
        c["method"],
        "--obstacles",
        c["obstacles"],
        "--robots",
        str(c["robots"]),
        "--steps",
        str(ticks),
        "--seeds",
        str(seeds),
        "--out",
        out,
        "--no-progress",
        # Test success every EVAL_EVERY_CHUNKS chunks, for the time-to-learn curves.
        "--set",
        f"eval_every={EVAL_EVERY_CHUNKS}",
    ]
    if c["failures"]:
        argv.append("--failures")
    if c.get("preset"):  # grid cells use the CLI's fast preset; other benchmarks name theirs
        argv += ["--preset", c["preset"]]
    for key, value in c["extra"].items():
        argv += ["--set", f"{key}={value}"]
    return argv


def run_cell(c, ticks, seeds, root=ROOT, runner=None):
    """Trains and evaluates one cell, then writes its JSON. `runner` is jaxswarm.run.main."""
    if runner is None:
        from jaxswarm.run import main as runner
    out = os.path.join(root, c["name"])
    if os.path.isfile(os.path.join(out, "config.json")) and os.path.isdir(
        os.path.join(out, "checkpoints")
    ):
        argv = ["--out", out, "--resume", "--no-progress"]
    else:
        argv = cell_argv(c, cell_ticks(c, ticks), seeds, out)
    start = time.time()
    code = runner(argv)
    if code != 0:
        raise RuntimeError(f"cell {c['name']} failed (exit code {code}); its folder is {out}")
    report = json.load(open(os.path.join(out, "eval.json")))
    config = json.load(open(os.path.join(out, "config.json")))
    rows = [json.loads(line) for line in open(os.path.join(out, "metrics.jsonl"))]
    wall_s = training_wall_s(rows, report.get("train_wall_s", time.time() - start))
    # Greedy test success during training (every eval_every chunks): time-to-learn per seed.
    curve = [
        {"tick": r["tick"], "wall_s": r["wall_s"], "per_seed": r["eval_per_seed"]}
        for r in rows
        if "eval_per_seed" in r
    ]
    record = {
        **c,
        "success_rate": report["success_rate"],
        "ci95": report["ci95"],
        "per_seed": report["per_seed"],
        "episodes": report["episodes"],
        "scripted_success_rate": report.get("scripted_success_rate"),
        # the second test set, 1000 layouts (absent from cells run before it existed)
        **{k: v for k, v in report.items() if k.endswith("_1000")},
        "train_wall_s": wall_s,
        "curve": curve,
        # The gate's curriculum opening when training stopped (tests use env.gate_opening).
        "final_gate_opening": rows[-1].get("gate_opening") if c["obstacles"] == "gate" else None,
        # The from-scratch command, also for a cell that was resumed to finish.
        "command": "python -m jaxswarm.run "
        + " ".join(cell_argv(c, config["config"]["total_ticks"], config["seeds"], out)),
        "config": config,
        **environment_record(),
    }
    write_atomically(cell_path(c, root), record)
    return record


# ------------------------------------------------------------------------------------------
# the results document


def load_results(root=ROOT):
    results = {}
    if not os.path.isdir(root):
        return results
    for name in sorted(os.listdir(root)):
        if name.endswith(".json"):
            try:
                record = json.load(open(os.path.join(root, name)))
            except ValueError:
                continue
            if isinstance(record, dict) and "name" in record:  # a cell, not another summary
                results[record["name"]] = record
    return results


def _fmt(record):
    if record is None:
        return "not run"
    low, high = record["ci95"]
    return f"{100 * record['success_rate']:.0f} [{100 * low:.0f}, {100 * high:.0f}]"


def _budget_lines(results):
    """What the cells were trained with, and the one place they depart from the preset's default."""
    if not results:
        return ["No cell has been run yet.", ""]
    # The grid's budget, each cell's ticks over its own multiple of it.
    ticks = sorted(
        {r["config"]["config"]["total_ticks"] // r.get("budget", 1) for r in results.values()}
    )
    seeds = sorted({len(r["per_seed"]) for r in results.values()})
    hours = sum(r["train_wall_s"] for r in results.values()) / 3600
    from jaxswarm.config import fast_config

    default = fast_config().total_ticks
    same = ticks == [default]
    return [
        f"Budget: {' or '.join(map(str, ticks))} training ticks of 32 environments per seed "
        f"({TABLE2_BUDGET} times that for Table II, which says why),",
        f"{' or '.join(map(str, seeds))} seeds per cell, "
        + (
            "and otherwise the fast preset's defaults (its budget included), chosen so that"
            if same
            else f"the fast preset's defaults otherwise (its budget is {default} ticks), so that"
        ),
        "the whole grid fits in about 8 hours of the 2-core machine.",
        f"{len(results)} of {len(grid())} cells have been run, {hours:.1f} h of training in all.",
        "",
    ]


def _command(record):
    """The from-scratch command of a cell record (older records may hold a --resume one)."""
    c = {k: record[k] for k in ("name", "part", "algo", "method", "obstacles", "robots")}
    c.update(failures=record["failures"], extra=record["extra"])
    config = record["config"]
    ticks = config["config"].get("total_ticks", "?")
    out = os.path.join(ROOT, record["name"])
    return "python -m jaxswarm.run " + " ".join(cell_argv(c, ticks, config["seeds"], out))


def _relation(a, b):
    """How cell a stands against cell b, by their 95% intervals."""
    if a["ci95"][0] > b["ci95"][1]:
        return "beats"
    if a["ci95"][1] < b["ci95"][0]:
        return "loses to"
    return "is not separable from"


def _compare(a, b, a_name, b_name):
    """'A beats B (a vs b)': how cell a stands against cell b, by their 95% intervals."""
    return f"{a_name} {_relation(a, b)} {b_name} ({_fmt(a)} vs {_fmt(b)})"


def _scripted_rates(results, robots=4):
    """The scripted controller's success per obstacle set, as evaluated beside the cells of
    `robots` robots (8-robot cells are Table II's, with failures)."""
    rates = {}
    for record in results.values():
        if record.get("scripted_success_rate") is not None and record["robots"] == robots:
            rates.setdefault(record["obstacles"], record["scripted_success_rate"])
    return {o: rates[o] for o in OBSTACLE_SETS if o in rates}


def _reward_section(results):
    lines = [
        "",
        "## The paper's reward beside ours (TD3, 2 cylinders, everything else equal)",
        "",
        "The grid trains with the `push` reward and a time penalty (docs/FIDELITY.md); these cells",
        "change only `env.reward` back to the paper's.",
        "",
        "| method | paper reward | push reward |",
        "|---|---|---|",
    ]
    for method in ("ic", "gsp"):
        paper_reward = results.get(
            cell("reward", "td3", method, "2", extra={"env.reward": "paper"})["name"]
        )
        push = results.get(cell("table1", "td3", method, "2")["name"])
        lines.append(f"| TD3-{method.upper()} | {_fmt(paper_reward)} | {_fmt(push)} |")
    return lines


def _beyond_section(results, analysis):
    lines = ["", "## Beyond the paper", "", "GSP trained as DDPG (the paper) or by regression:", ""]
    ddpg = results.get(cell("table1", "td3", "gsp", "2")["name"])
    mse = results.get(cell("beyond", "td3", "gsp", "2", extra={"gsp.mode": "mse"})["name"])
    lines += [
        "| TD3-GSP, 2 cylinders | success |",
        "|---|---|",
        f"| GSP as DDPG | {_fmt(ddpg)} |",
        f"| GSP by regression | {_fmt(mse)} |",
    ]
    if ddpg and mse:
        lines += ["", f"{_compare(mse, ddpg, 'Regression', 'DDPG')}."]
    lines += _ablation_lines(results)
    transfer = analysis.get("transfer", {})
    if transfer:
        sizes = sorted({int(n) for t in transfer.values() for n in t})
        lines += [
            "",
            "A policy trained with 4 robots (TD3, 2 cylinders), run with other swarm sizes on the",
            "same 100 layouts (GSP hears the first 4 broadcasts, zeros for missing robots):",
            "",
            "| policy | " + " | ".join(f"{n} robots" for n in sizes) + " |",
            "|---|" + "---|" * len(sizes),
        ]
        for name, by_size in transfer.items():
            lines.append(
                f"| {name} | " + " | ".join(_fmt(by_size.get(str(n))) for n in sizes) + " |"
            )
    impact = analysis.get("probe_impact")
    if impact:
        lines += [
            "",
            "GSP probe (figure below): spread of the predicted heading change when only robot k's",
            "slot is fed the sine sweep, per seed (the paper found robots 0 and 1 mattered most):",
            "",
            "| seed | "
            + " | ".join(f"robot {k}" for k in range(len(impact["per_seed"][0])))
            + " |",
            "|---|" + "---|" * len(impact["per_seed"][0]),
        ]
        for seed, row in zip(impact["seeds"], impact["per_seed"], strict=True):
            lines.append(f"| {seed} | " + " | ".join(f"{v:.2e}" for v in row) + " |")
    roles = analysis.get("roles")
    if roles:
        lines += [
            "",
            "Roles: on how many of the 100 test episodes each robot is the one facing the goal",
            "at tick 300 (the paper saw robot 1 lead in every episode):",
            "",
        ]
        for method, counts in roles.items():
            lines.append(
                f"- {method}: " + "; ".join(f"seed {s}: {counts[s]}" for s in range(len(counts)))
            )
    failures = analysis.get("failures")
    if failures:
        total = sum(row["failures"] for rows in failures.values() for row in rows)
        near = sum(row["within_1m"] for rows in failures.values() for row in rows)
        lines += [
            "",
            "How the 2-cylinder TD3 cells fail: every failure is a timeout (episodes end only at",
            f"the goal or the limit); {near} of {total} failed episodes ended within 1 m of the",
            "goal circle (on the way but too slow; far from it means stuck or lost):",
            "",
            "| policy | seed | failures | ended within 1 m of the goal | median ticks, successes |",
            "|---|---|---|---|---|",
        ]
        for name, rows in failures.items():
            for row in rows:
                median = row["median_success_ticks"]
                lines.append(
                    f"| {name} | {row['seed']} | {row['failures']} | {row['within_1m']} | "
                    f"{'-' if median is None else f'{median:.0f}'} of {row['time_limit']} |"
                )
    shares = analysis.get("leader_share")
    if shares:
        lines += [
            "",
            "How fixed the roles are: at each tick, the share of running episodes led by the most",
            "common leader, averaged over ticks (25% with 4 robots means no role at all, 100% one",
            "robot always leads; the figure `roles.png` shows the shares over time):",
            "",
        ]
        for method, data in shares.items():
            values = []
            for seed, share in zip(data["seeds"], data["per_seed"], strict=True):
                share = np.asarray(share)
                active = share.sum(axis=1) > 0
                values.append(f"seed {seed}: {100 * share[active].max(axis=1).mean():.0f}%")
            lines.append(f"- {method}: " + "; ".join(values))
    return lines


def _ablation_lines(results):
    """TD3 with one of its additions to DDPG taken away, between TD3 and DDPG."""
    records = ablation_records(results)
    (_, td3), ablations, (_, ddpg) = records[0], records[1:-1], records[-1]
    rows = [
        ("TD3 (twin critics, policy delay 2, target smoothing)", td3),
        *((f"TD3, {label}", record) for label, record in ablations),
        ("DDPG (none of the three)", ddpg),
    ]
    lines = [
        "",
        "Why TD3 trails DDPG here: TD3-IC on 4 cylinders (its largest gap in Table I) with one",
        "of TD3's three additions to DDPG taken away at a time, everything else equal (policy",
        "delay 1: the actor and targets step with every critic update, not every second; one",
        "critic: no minimum over twin critics; no target smoothing: no noise on the target's",
        "action):",
        "",
        "| IC, 4 cylinders | success |",
        "|---|---|",
        *(f"| {name} | {_fmt(record)} |" for name, record in rows),
    ]
    if not (td3 and ddpg):
        return lines
    # Does taking one addition away lift TD3, and does it close the gap to DDPG?
    compared = [f"- {_compare(td3, ddpg, 'TD3', 'DDPG')}."]
    for label, record in ablations:
        if record:
            compared.append(
                f"- {_compare(record, td3, label.capitalize(), 'TD3')}; "
                f"{_compare(record, ddpg, 'it', 'DDPG')}."
            )
    return lines + [""] + compared


def _curve_lines(results):
    """Per algorithm, from the test-success curves: does the budget or the swing limit it?"""
    lines = []
    # Table II's cells train longer, with 8 robots: their own line.
    groups = [(algo, ("table1", "gk"), algo.upper()) for algo in ALGOS]
    groups.append(("td3", ("table2",), "TD3 in Table II (8 robots with failures)"))
    for algo, parts, label in groups:
        rises, gaps, cells = [], [], 0
        for record in results.values():
            curve = record.get("curve") or []
            # The paper-reward and regression cells are other questions; they stay out.
            if record["algo"] != algo or record["part"] not in parts or len(curve) < 3:
                continue
            cells += 1
            final = np.asarray(curve[-1]["per_seed"])
            two_thirds = 2 * curve[-1]["tick"] / 3
            earlier = min(curve[:-1], key=lambda point: abs(point["tick"] - two_thirds))
            rises.extend(100 * (final - np.asarray(earlier["per_seed"])))
            best = np.max([point["per_seed"] for point in curve], axis=0)
            gaps.extend(100 * (best - final))
        if cells:
            lines.append(
                f"- {label} ({cells} cell(s)): the last third of training moved a seed's "
                f"success by {np.mean(rises):+.0f} points on average; the final policy is "
                f"{np.mean(gaps):.0f} points below the best point of its own curve."
            )
    if not lines:
        return []
    return [
        "",
        "## Budget or swing: what the learning curves say",
        "",
        "The curves are test success every 6 000 ticks, per seed. A large rise over the last third",
        "means the budget holds the cell back; a large gap between the final policy and the best",
        "point of its curve means the greedy policy swings from one evaluation to the next. (The",
        "best point is chosen on the test layouts, so it is not a fair result to report.)",
        "",
        *lines,
    ]


def _superseded_section(results, superseded):
    """The numbers a fix replaced, beside the ones trained since (a before/after of the fix)."""
    if not superseded:
        return []
    lines = [
        "",
        "## Superseded cells",
        "",
        f"Kept in `{SUPERSEDED}/`, {SUPERSEDED_WHY}. Each is redone by the grid under its",
        "own name; the last column fills in as it is.",
        "",
        "| cell | before the fix | now |",
        "|---|---|---|",
    ]
    for name, record in sorted(superseded.items()):
        lines.append(f"| {name} | {_fmt(record)} | {_fmt(results.get(name))} |")
    return lines


def _differences_section(results):
    gaps = [
        100 * record["success_rate"] - PAPER_TABLE1[(o, a, m)]
        for (o, a, m) in PAPER_TABLE1
        if (record := results.get(cell("table1", a, m, o)["name"]))
    ]
    lines = ["", "## Where we differ from the paper, and why we think so", ""]
    if gaps:
        lines += [
            f"- Over the {len(gaps)} Table I cell(s) run, our success is on average "
            f"{np.mean(gaps):+.0f} points from the paper's (from {min(gaps):+.0f} to "
            f"{max(gaps):+.0f}).",
        ]
    lines += [
        "- Physics: ours is quasi-static (the wheels' velocities map to one rigid twist of the",
        "  aggregate each tick, contacts push it out and it slides); ARGoS integrates dynamics",
        "  with its own contact model. Turning and sliding along obstacles differ; absolute",
        "  success rates are not expected to match: the differences between methods are the point.",
        "- Reward and budget: the grid uses the `push` reward with a time penalty and a wheel",
        "  change bound of 1 cm/s per tick, 32 environments per seed and the budget above. For the",
        "  paper's reward see its section above; in the learning check (benchmarks/README.md,",
        "  `benchmarks/results/learning_check.jsonl`) the whole paper preset with TD3 stayed at",
        "  0% over 60 000 ticks. The paper does not state its training length.",
        "- Seeds: each of our numbers is a mean over training seeds with a 95% Student-t interval;",
        "  the paper reports one number per cell, so a difference of a few points is within what",
        "  seed-to-seed variation alone produces here.",
        "- The SPEC section 9 choices (authors' code against the paper's text) are in",
        "  docs/FIDELITY.md, each with its config field.",
    ]
    return lines


def _figures_section(figures):
    if not figures:
        return []
    lines = [
        "",
        "## Figures",
        "",
        "The learning curves are redrawn from the cell records with every report; the probe,",
        "trajectories and roles come from the trained checkpoints, by",
        "`python -m benchmarks.paper --figures`.",
        "",
    ]
    for name, caption in figures:
        lines += [f"![{caption}](figures/{name})", "", f"*{caption}*", ""]
    return lines


FIGURE_CAPTIONS = (
    ("curves_td3_ic_gk_gsp.png", "TD3 with IC, GK and GSP: test success during training"),
    ("time_to_learn_2.png", "Time to learn: 2-cylinder cells, success against wall-clock"),
    ("curves_table1_2.png", "Table I, 2 cylinders: test success during training"),
    ("curves_table1_4.png", "Table I, 4 cylinders: test success during training"),
    ("curves_table1_gate.png", "Table I, gate: test success during training"),
    ("curves_table2.png", "Table II, TD3 with 8 robots and failures: test success during training"),
    ("curves_reward.png", "TD3 on 2 cylinders, the paper's reward beside the push reward"),
    ("curves_ablation.png", "TD3-IC, 4 cylinders, one of TD3's additions taken away; and DDPG"),
    ("gsp_probe.png", "The GSP probe: sine sweeps into each robot's slot, alone and together"),
    ("trajectories_2.png", "TD3-GSP trajectories, 2 cylinders, heading strokes along them"),
    ("trajectories_gate.png", "TD3-GSP trajectories, gate"),
    ("roles.png", "Which robot faces the goal, per seed, IC and GSP"),
    ("table2_failures.png", "Table II cells: test success against the number of failures"),
)


FIGURES_DIR = os.path.join("docs", "figures")


def existing_figures(directory=FIGURES_DIR):
    return [(n, c) for n, c in FIGURE_CAPTIONS if os.path.isfile(os.path.join(directory, n))]


def _table2_failure_lines(by_obstacles):
    """Table II's cells split by how many robots each test layout draws to fail."""
    if not by_obstacles:
        return []
    methods = [m for m in ("IC", "GK", "GSP") if any(m in d for d in by_obstacles.values())]
    lines = [
        "",
        "The same cells by the number of robots each test layout draws to fail (mean success of",
        "the seeds, %; a failure tick can fall after the episode has ended, and the groups are",
        "the layouts', the same for every method):",
        "",
        "| obstacles | robots drawn to fail | test layouts | " + " | ".join(methods) + " |",
        "|---|---|---|" + "---|" * len(methods),
    ]
    for obstacles, by_method in sorted(by_obstacles.items()):
        counts = sorted({k for groups in by_method.values() for k in groups}, key=int)
        for k in counts:
            layouts = next(g[k]["episodes"] for g in by_method.values() if k in g)
            rates = [
                f"{100 * np.mean(by_method[m][k]['per_seed']):.0f}"
                if m in by_method and k in by_method[m]
                else "not run"
                for m in methods
            ]
            lines.append(f"| {obstacles} | {k} | {layouts} | " + " | ".join(rates) + " |")
    return lines


def _short_budget_lines(short_budget):
    """Why Table II trains longer, from the cells that were run at the grid's own budget."""
    lines = [f"These cells train {TABLE2_BUDGET} times the grid's budget."]
    for name, record in sorted(short_budget.items()):
        seeds = ", ".join(f"{100 * v:.0f}" for v in record["per_seed"].values())
        lines.append(
            f"At {record['config']['config']['total_ticks']} ticks, {name} reached "
            f"{_fmt(record)} (seeds {seeds}%; the scripted controller "
            f"{100 * record['scripted_success_rate']:.0f}%), too little learning to compare"
            f" the methods by (kept in `{SHORT_BUDGET}/`)."
        )
    return [" ".join(lines), ""]


def render_results(results, analysis=None, figures=(), superseded=None, short_budget=None) -> str:
    """docs/RESULTS.md from the cell records (never typed by hand)."""
    lines = [
        "# Results: the paper's experiments, regenerated",
        "",
        "Generated by `python -m benchmarks.paper --report` from",
        "`benchmarks/results/paper/*.json`; do not edit by hand. Each cell: mean success (%) on",
        "the 100 fixed test layouts over its training seeds, with the 95% Student-t interval over",
        "seeds in brackets; the paper's number after the slash. Our physics is quasi-static, not",
        "ARGoS's dynamics, and the fast preset departs from the paper where docs/FIDELITY.md says,",
        "so equal numbers are not expected; the comparisons between methods are the point.",
        "",
        *_budget_lines(results),
        "## Table I: success with obstacles, 4 robots",
        "",
        "| obstacles | "
        + " | ".join(f"{a.upper()}-{m.upper()}" for a in ALGOS for m in ("ic", "gsp"))
        + " |",
        "|---|" + "---|" * 8,
    ]
    for obstacles in OBSTACLE_SETS:
        row = [obstacles]
        for algo in ALGOS:
            for method in ("ic", "gsp"):
                record = results.get(cell("table1", algo, method, obstacles)["name"])
                row.append(f"{_fmt(record)} / {PAPER_TABLE1[(obstacles, algo, method)]}")
        lines.append("| " + " | ".join(row) + " |")
    scripted = _scripted_rates(results)
    lines += [
        "",
        "Baseline, the scripted controller (no learning, the same 100 layouts;",
        "`python -m jaxswarm.run --algo scripted --obstacles X`): "
        + ", ".join(f"obstacles {o}: {100 * r:.0f}%" for o, r in scripted.items())
        + ("." if scripted else "not yet recorded (it is evaluated with every cell)."),
    ]
    openings = [
        r["final_gate_opening"] for r in results.values() if r.get("final_gate_opening") is not None
    ]
    if openings:
        lines += [
            "",
            "Gate cells are tested at the 4 m opening; within the budget the curriculum (0.5 m",
            "narrower every 50 finished episodes from 9.7 m) reached "
            f"{min(openings):.1f}-{max(openings):.1f} m when training stopped.",
        ]
    lines += [
        "",
        "## GK against IC and GSP, TD3, 4 robots",
        "",
        "| obstacles | TD3-IC | TD3-GK | TD3-GSP |",
        "|---|---|---|---|",
    ]
    for obstacles in OBSTACLE_SETS:
        row = [
            _fmt(results.get(gk_comparison_cell(m, obstacles)["name"])) for m in ("ic", "gk", "gsp")
        ]
        lines.append(f"| {obstacles} | " + " | ".join(row) + " |")
    lines += [
        "",
        "## Table II: TD3 with failures, 8 robots",
        "",
        *_short_budget_lines(short_budget or {}),
        "| obstacles | TD3-IC | TD3-GK | TD3-GSP |",
        "|---|---|---|---|",
    ]
    for obstacles in ("2", "4"):
        row = [obstacles]
        for method in ("ic", "gk", "gsp"):
            record = results.get(table2_cell(method, obstacles)["name"])
            row.append(f"{_fmt(record)} / {PAPER_TABLE2[(obstacles, method)]}")
        lines.append("| " + " | ".join(row) + " |")
    scripted = _scripted_rates({**(short_budget or {}), **results}, robots=8)
    if scripted:
        lines += [
            "",
            "Baseline, the scripted controller with 8 robots and the same failures: "
            + ", ".join(f"obstacles {o}: {100 * r:.0f}%" for o, r in scripted.items())
            + ".",
        ]
    lines += _table2_failure_lines((analysis or {}).get("table2_failures", {}))
    lines += [
        "",
        "## Claims, from our numbers",
        "",
        "With 3 seeds a 95% interval is wide (the t quantile is 4.3), so most single pairs are",
        "not separable; the pooled line after them compares the means over every pair run.",
        "",
    ]
    verdicts, differences = [], []
    for obstacles in OBSTACLE_SETS:
        for algo in ALGOS:
            ic = results.get(cell("table1", algo, "ic", obstacles)["name"])
            gsp = results.get(cell("table1", algo, "gsp", obstacles)["name"])
            if ic and gsp:
                verdicts.append(
                    f"- {algo.upper()}, obstacles {obstacles}: {_compare(gsp, ic, 'GSP', 'IC')}."
                )
                differences.append(100 * (gsp["success_rate"] - ic["success_rate"]))
    if differences:
        wins = sum(d > 0 for d in differences)
        verdicts.append(
            f"- Pooled: GSP's mean is above IC's in {wins} of {len(differences)} pairs, by "
            f"{np.mean(differences):+.0f} points on average (the paper: above in all 12)."
        )
    ic_cells = [r for r in results.values() if r["method"] == "ic" and r["part"] == "table1"]
    if ic_cells:
        rates = [100 * v for r in ic_cells for v in r["per_seed"].values()]
        verdicts.append(
            f"- IC alone learns the task: across the {len(ic_cells)} Table I IC cell(s) run, "
            f"single seeds reached {min(rates):.0f}% to {max(rates):.0f}% (the scripted "
            "controller's numbers are under Table I)."
        )
    for name, by_size in (analysis or {}).get("transfer", {}).items():
        others = ", ".join(
            f"{n}: {100 * t['success_rate']:.0f}%" for n, t in by_size.items() if n != "4"
        )
        if "4" in by_size:
            verdicts.append(
                f"- Other swarm sizes: the 4-robot {name} policy (2 cylinders, "
                f"{100 * by_size['4']['success_rate']:.0f}% with 4 robots) runs with {others}."
            )
    lines += verdicts or ["- No pair of IC and GSP cells has been run yet."]
    # The paper's order with global information: GSP above GK above IC.
    ordered = (("gsp", "ic"), ("gsp", "gk"), ("gk", "ic"))
    for obstacles in OBSTACLE_SETS:
        four = {
            m: results.get(gk_comparison_cell(m, obstacles)["name"]) for m in ("ic", "gk", "gsp")
        }
        for a, b in ordered[1:]:  # GSP against IC is among the Table I verdicts above
            if four[a] and four[b]:
                lines.append(
                    f"- TD3, obstacles {obstacles}: "
                    f"{_compare(four[a], four[b], a.upper(), b.upper())}."
                )
    for obstacles in ("2", "4"):
        table2 = {m: results.get(table2_cell(m, obstacles)["name"]) for m in ("ic", "gk", "gsp")}
        for a, b in ordered:
            if table2[a] and table2[b]:
                lines.append(
                    f"- TD3, 8 robots with failures, obstacles {obstacles}: "
                    f"{_compare(table2[a], table2[b], a.upper(), b.upper())}."
                )
    lines += _reward_section(results) + _beyond_section(results, analysis or {})
    lines += _curve_lines(results) + _superseded_section(results, superseded)
    lines += _differences_section(results)
    lines += _figures_section(figures)
    lines += [
        "",
        "## Cells: time and command",
        "",
        "To redo a cell, delete its JSON and run `python -m benchmarks.paper <cell name>`; the",
        "command column is what that runs. Wall time covers training and the evaluations during",
        "it, on the 2-core machine, often shared with other work (pessimistic, then).",
        "",
        "| cell | seeds | training wall time (s) | command |",
        "|---|---|---|---|",
    ]
    notes = []
    for name, record in sorted(results.items()):
        mark = ""
        if record.get("train_wall_note"):
            notes.append(record["train_wall_note"])
            mark = " " + "*" * len(notes)
        lines.append(
            f"| {name} | {len(record['per_seed'])} | {record['train_wall_s']:.0f}{mark} | "
            f"`{_command(record)}` |"
        )
    lines += [""] + [f"{'*' * (i + 1)} {note}." for i, note in enumerate(notes)]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------
# the figures README.md and benchmarks/README.md quote, generated from the same files


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "parts",
        nargs="*",
        help="parts or cell-name patterns, run in order (default: every part)",
    )
    parser.add_argument("--ticks", type=int, default=36_000, help="training ticks per cell")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--list", action="store_true", help="list cells and the estimate")
    parser.add_argument(
        "--report",
        action="store_true",
        help="only regenerate docs/RESULTS.md and the READMEs' generated blocks",
    )
    parser.add_argument(
        "--figures", action="store_true", help="also redo the figures and analyses (docs/figures)"
    )
    parser.add_argument("--root", default=ROOT)
    args = parser.parse_args(argv)
    os.makedirs(args.root, exist_ok=True)
    # --report and --figures only read finished cells: they never start training.
    if args.parts and (args.report or args.figures):
        parser.error("--report and --figures take no parts: they never train")
    if not (args.report or args.figures):
        try:
            todo = [c for c in select(grid(), args.parts or PARTS) if not is_done(c, args.root)]
        except ValueError as error:
            parser.error(str(error))
        total = sum(estimate_seconds(c, args.ticks, args.seeds) for c in todo)
        print(
            f"{len(todo)} cells to run, estimated {total / 3600:.1f} h on the 2-core machine "
            f"({args.ticks} ticks x {args.seeds} seeds each, Table II {TABLE2_BUDGET}x the ticks)",
            flush=True,
        )
        for c in todo:
            print(f"  {c['name']}: ~{estimate_seconds(c, args.ticks, args.seeds) / 60:.0f} min")
        if not args.list:
            for c in todo:
                record = run_cell(c, args.ticks, args.seeds, args.root)
                print(f"{c['name']}: {_fmt(record)}", flush=True)
                write_report(args.root)
    if args.figures:
        from benchmarks.paper_analysis import make_figures

        make_figures(load_results(args.root), args.root)
    if args.report or args.figures or not args.list:
        write_report(args.root)


def write_report(root):
    """docs/RESULTS.md, and the learning curves in the figures folder beside it; for another
    root (a scratch grid), its own RESULTS.md and figures/ inside it, never the docs'."""
    from benchmarks.paper_analysis import ANALYSIS, make_record_figures

    try:
        with open(ANALYSIS) as f:
            analysis = json.load(f)
    except (OSError, ValueError):
        analysis = {}
    results = load_results(root)
    results_md = RESULTS_MD if root == ROOT else os.path.join(root, "RESULTS.md")
    figures = os.path.join(os.path.dirname(results_md), "figures")
    make_record_figures(results, figures)
    superseded = load_results(SUPERSEDED) if root == ROOT else {}
    short_budget = load_results(SHORT_BUDGET) if root == ROOT else {}
    text = render_results(results, analysis, existing_figures(figures), superseded, short_budget)
    write_text_atomically(results_md, text)
    if root == ROOT:  # the READMEs quote the grid's own files, never a scratch root's
        from benchmarks import readme_figures

        readme_figures.write_readmes()


def write_text_atomically(path, text):
    files.write_text_atomically(path, text)


if __name__ == "__main__":
    main()
