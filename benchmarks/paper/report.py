"""The report: docs/RESULTS.md generated from the cell records (never typed by hand), with the
learning-curve figures beside it and the READMEs' generated blocks."""

import json
import os

import numpy as np

from benchmarks.paper.cells import (
    ALGOS,
    OBSTACLE_SETS,
    PAPER_TABLE1,
    PAPER_TABLE2,
    TABLE2_BUDGET,
    ablation_records,
    cell,
    gk_comparison_cell,
    grid,
    table2_cell,
)
from benchmarks.paper.claims import claims_section, compare
from benchmarks.paper.figures import existing_figures, make_record_figures
from benchmarks.paper.records import (
    ANALYSIS,
    ROOT,
    SHORT_BUDGET,
    SUPERSEDED,
    SUPERSEDED_WHY,
    fmt,
    load_results,
    scripted_rates,
)
from benchmarks.paper.running import from_scratch_command
from jaxswarm.files import write_text_atomically

RESULTS_MD = os.path.join("docs", "RESULTS.md")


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
        lines.append(f"| TD3-{method.upper()} | {fmt(paper_reward)} | {fmt(push)} |")
    return lines


def _beyond_section(results, analysis):
    lines = ["", "## Beyond the paper", "", "GSP trained as DDPG (the paper) or by regression:", ""]
    ddpg = results.get(cell("table1", "td3", "gsp", "2")["name"])
    mse = results.get(cell("beyond", "td3", "gsp", "2", extra={"gsp.mode": "mse"})["name"])
    lines += [
        "| TD3-GSP, 2 cylinders | success |",
        "|---|---|",
        f"| GSP as DDPG | {fmt(ddpg)} |",
        f"| GSP by regression | {fmt(mse)} |",
    ]
    if ddpg and mse:
        lines += ["", f"{compare(mse, ddpg, 'Regression', 'DDPG')}."]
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
                f"| {name} | " + " | ".join(fmt(by_size.get(str(n))) for n in sizes) + " |"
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
        *(f"| {name} | {fmt(record)} |" for name, record in rows),
    ]
    if not (td3 and ddpg):
        return lines
    # Does taking one addition away lift TD3, and does it close the gap to DDPG?
    compared = [f"- {compare(td3, ddpg, 'TD3', 'DDPG')}."]
    for label, record in ablations:
        if record:
            compared.append(
                f"- {compare(record, td3, label.capitalize(), 'TD3')}; "
                f"{compare(record, ddpg, 'it', 'DDPG')}."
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
        lines.append(f"| {name} | {fmt(record)} | {fmt(results.get(name))} |")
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
            f"{fmt(record)} (seeds {seeds}%; the scripted controller "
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
                row.append(f"{fmt(record)} / {PAPER_TABLE1[(obstacles, algo, method)]}")
        lines.append("| " + " | ".join(row) + " |")
    scripted = scripted_rates(results)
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
            fmt(results.get(gk_comparison_cell(m, obstacles)["name"])) for m in ("ic", "gk", "gsp")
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
            row.append(f"{fmt(record)} / {PAPER_TABLE2[(obstacles, method)]}")
        lines.append("| " + " | ".join(row) + " |")
    scripted = scripted_rates({**(short_budget or {}), **results}, robots=8)
    if scripted:
        lines += [
            "",
            "Baseline, the scripted controller with 8 robots and the same failures: "
            + ", ".join(f"obstacles {o}: {100 * r:.0f}%" for o, r in scripted.items())
            + ".",
        ]
    lines += _table2_failure_lines((analysis or {}).get("table2_failures", {}))
    lines += claims_section(results, analysis)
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
            f"`{from_scratch_command(record)}` |"
        )
    lines += [""] + [f"{'*' * (i + 1)} {note}." for i, note in enumerate(notes)]
    return "\n".join(lines) + "\n"


def write_report(root):
    """docs/RESULTS.md, and the learning curves in the figures folder beside it; for another
    root (a scratch grid), its own RESULTS.md and figures/ inside it, never the docs'."""
    try:
        with open(ANALYSIS) as f:
            analysis = json.load(f)
    except (OSError, ValueError):
        analysis = {}
    results = load_results(root)
    results_md = RESULTS_MD if root == ROOT else os.path.join(root, "RESULTS.md")
    figures_dir = os.path.join(os.path.dirname(results_md), "figures")
    make_record_figures(results, figures_dir)
    superseded = load_results(SUPERSEDED) if root == ROOT else {}
    short_budget = load_results(SHORT_BUDGET) if root == ROOT else {}
    text = render_results(
        results, analysis, existing_figures(figures_dir), superseded, short_budget
    )
    write_text_atomically(results_md, text)
    if root == ROOT:  # the READMEs quote the grid's own files, never a scratch root's
        from benchmarks import readme_figures

        readme_figures.write_readmes()
