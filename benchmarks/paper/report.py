"""The report: docs/RESULTS.md generated from the cell records (never typed by hand), with the
learning-curve figures beside it and the READMEs' generated blocks."""

import json
import os

import numpy as np

from benchmarks.paper.beyond import beyond_section, load_ctce, load_sim_to_sim
from benchmarks.paper.cells import (
    ALGOS,
    CONTROL_OBSTACLES,
    EARLIER_PARTS,
    GATE_TICKS,
    GRID_PRESET,
    GRID_SEEDS,
    GRID_TICKS,
    METHODS,
    OBSTACLE_SETS,
    PAPER_BUDGET_TICKS,
    PAPER_TABLE1,
    PAPER_TABLE2,
    ablation_records,
    cell,
    estimate_hours,
    estimate_seconds,
    gk_comparison_cell,
    grid,
    table2_cell,
)
from benchmarks.paper.claims import claims_section, compare
from benchmarks.paper.figures import existing_figures, make_record_figures
from benchmarks.paper.records import (
    ANALYSIS,
    ANALYSIS_SOURCE,
    EARLIER,
    EARLIER_WHY,
    ROOT,
    SHORT_BUDGET,
    STRONG_HISTORY,
    SUPERSEDED,
    SUPERSEDED_WHY,
    BusyNotes,
    fmt,
    gsp_changes,
    learner_changes,
    load_results,
    pace,
    scripted_rates,
    ticks_changes,
)
from benchmarks.paper.running import env_changes, from_scratch_command
from jaxswarm.files import write_text_atomically

RESULTS_MD = os.path.join("docs", "RESULTS.md")


def _spaced(n):
    """1000000 -> "1 000 000" (the documents' thousands separator)."""
    return f"{n:,}".replace(",", " ")


def _budget_lines(results):
    """What the grid's cells train with, and how much of it has run."""
    every = grid()
    estimate = estimate_hours(every)
    hours = sum(r["train_wall_s"] for r in results.values()) / 3600
    done = sum(c["name"] in results for c in every)
    ticks = "; on the gate ".join(
        ", ".join(f"{a.upper()} {_spaced(t)}" for a, t in table.items())
        for table in (GRID_TICKS, GATE_TICKS)
    )
    lines = [
        f"Budget: the {GRID_PRESET} preset (the CLI's default) with {GRID_SEEDS} seeds a cell and",
        f"training ticks of 32 environments per seed by algorithm ({ticks}); the",
        f"paper-budget cells train the paper's preset for {_spaced(PAPER_BUDGET_TICKS)} ticks of "
        "one environment.",
        f"Estimated {estimate:.1f} h of the 2-core machine for all {len(every)} cells "
        "(`python -m benchmarks.paper --list`);",
        f"{done} of them have been run, {hours:.1f} h of training in all.",
    ]
    return lines + _pace_lines(results, every) + _stale_lines(results) + [""]


def _stale_lines(results):
    """The cells whose learner or environment settings their preset has changed since they
    trained, or whose ticks the grid has, grouped by the change."""
    groups = {}
    for name, record in sorted(results.items()):
        changes = {
            **{f"{record['algo']}.{k}": change for k, change in learner_changes(record).items()},
            **{f"gsp.{k}": change for k, change in gsp_changes(record).items()},
            **{f"env.{k}": change for k, change in env_changes(record).items()},
        }
        said = [f"{k} {was} where the preset now has {now}" for k, (was, now) in changes.items()]
        said += [
            f"{was} ticks where the grid now has {now}"
            for was, now in ticks_changes(record).values()
        ]
        if said:
            groups.setdefault(", ".join(said), []).append(name)
    if not groups:
        return []
    count = sum(len(names) for names in groups.values())
    return [
        f"{count} {'cell' if count == 1 else 'cells'} trained with settings "
        "their preset or the grid has changed since, and not trained again yet: "
        + "; ".join(f"{', '.join(names)} ({said})" for said, names in groups.items())
        + "."
    ]


def _pace_lines(results, every):
    """The estimate against what the cells run so far took."""
    counted, ratio = pace(results, every)
    if ratio is None:
        return []
    remaining = [c for c in every if "train_wall_s" not in results.get(c["name"], {})]
    lines = [
        f"Of those, the {counted} timed with nothing else running took {ratio:.1f} times their",
        "estimate (training, selection and evaluations, measured on a machine whose speed varied",
        "about 3x between days)" + ("; at that" if remaining else "."),
    ]
    if remaining:
        left = sum(estimate_seconds(c) for c in remaining) * ratio / 3600
        others = "cell needs" if len(remaining) == 1 else "cells need"
        lines.append(f"pace the other {len(remaining)} {others} {left:.1f} h.")
    return lines


def _table(results, columns, rows, layouts=""):
    """A Markdown table: rows of (label, [cell per column], [paper's number or None])."""
    lines = ["| " + " | ".join(columns) + " |", "|---|" + "---|" * (len(columns) - 1)]
    for label, row_cells, paper_numbers in rows:
        entries = []
        for c, paper in zip(row_cells, paper_numbers, strict=True):
            record = results.get(c["name"]) if c else None
            text = fmt(record, layouts)
            entries.append(text if paper is None else f"{text} / {paper}")
        lines.append(f"| {label} | " + " | ".join(entries) + " |")
    return lines


def _table1_rows():
    return [
        (
            obstacles,
            [cell("table1", a, m, obstacles) for a in ALGOS for m in ("ic", "gsp")],
            [PAPER_TABLE1[(obstacles, a, m)] for a in ALGOS for m in ("ic", "gsp")],
        )
        for obstacles in OBSTACLE_SETS
    ]


def _scripted_line(results, robots=4, words="the scripted controller"):
    on_100 = scripted_rates(results, robots)
    on_1000 = scripted_rates(results, robots, "_1000")
    if not on_100:
        return f"Baseline, {words}: not yet recorded (it is evaluated with every cell)."
    parts = []
    for o, rate in on_100.items():
        part = f"obstacles {o}: {100 * rate:.0f}%"
        if o in on_1000:
            part += f" ({100 * on_1000[o]:.1f}% on the 1000)"
        parts.append(part)
    return f"Baseline, {words}: " + ", ".join(parts) + "."


def _reward_section(results):
    lines = [
        "",
        "## Earlier grid: the paper's reward beside ours (TD3, 2 cylinders, all else equal)",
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


def _beyond_section(results):
    lines = [
        "",
        "## Earlier grid: beyond the paper",
        "",
        "GSP trained as DDPG (the paper) or by regression:",
        "",
    ]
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
    return lines + _ablation_lines(results)


def _policy_analysis_section(analysis):
    """What the trained TD3 policies do: swarm-size transfer, the GSP probe, roles, failures."""
    if not analysis:
        return []
    lines = [
        "",
        "## What the trained policies do",
        "",
        "From the checkpoints of " + analysis.get("source", ANALYSIS_SOURCE) + ", by",
        "`python -m benchmarks.paper --figures` on the machine that trained them.",
    ]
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
    return lines + _table2_failure_lines(analysis.get("table2_failures", {}))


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
        "## Earlier grid: budget or swing, what the learning curves say",
        "",
        "The curves are test success every 6 000 ticks, per seed. A large rise over the last third",
        "means the budget holds the cell back; a large gap between the final policy and the best",
        "point of its curve means the greedy policy swings from one evaluation to the next. (The",
        "best point is chosen on the test layouts, so it is not a fair result to report.)",
        "",
        *lines,
    ]


def _superseded_section(results, earlier, superseded, stages=()):
    """Every table cell's numbers over the grid's history: before the fixes of 2026-12-14, the
    earlier grid (fast preset, 3 seeds), each kept stage of the strong grid (`stages`: pairs of
    records.Stage and its records, oldest first; a stage without records has no column), and
    now (the strong preset, 5 seeds)."""
    superseded = superseded or {}
    stages = [(stage, kept) for stage, kept in stages if kept]
    names = sorted(
        {n for n, r in earlier.items() if r["part"] not in EARLIER_PARTS}
        | set(superseded)
        | {n for _, kept in stages for n in kept}
    )
    if not names:
        return []
    lines = [
        "",
        "## Each table cell over the grid's history",
        "",
        f"Before the fix: kept in `{SUPERSEDED}/`, {SUPERSEDED_WHY}. Earlier grid: kept in",
        f"`{EARLIER}/`. Now: the grid above, which fills in as it runs.",
    ]
    lines += [f"{stage.label}: kept in `{stage.folder}/`, {stage.why}." for stage, _ in stages]
    header = (
        "| cell | before the fix | earlier grid (fast, 3 seeds) | "
        + "".join(f"{stage.column} | " for stage, _ in stages)
        + "now |"
    )
    lines += ["", header, "|---" * (header.count("|") - 1) + "|"]
    for name in names:
        before = superseded.get(name)
        row = f"| {name} | {fmt(before) if before else '-'} | {fmt(earlier.get(name))} | "
        for _, kept in stages:
            row += f"{fmt(kept[name]) if name in kept else '-'} | "
        lines.append(row + f"{fmt(results.get(name))} |")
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
        "  change bound of 1 cm/s per tick, 32 environments per seed, 3-step returns, LayerNorm",
        "  and the budget above. The paper's own reward and settings are the paper-budget cells",
        "  above, and the earlier grid's reward cells below. The paper does not state its",
        "  training length.",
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
        "Table II's cells by the number of robots each test layout draws to fail (mean success of",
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
    lines = ["The earlier grid trained its Table II cells at twice its budget."]
    for name, record in sorted(short_budget.items()):
        seeds = ", ".join(f"{100 * v:.0f}" for v in record["per_seed"].values())
        lines.append(
            f"At {record['config']['config']['total_ticks']} ticks, {name} reached "
            f"{fmt(record)} (seeds {seeds}%; the scripted controller "
            f"{100 * record['scripted_success_rate']:.0f}%), too little learning to compare"
            f" the methods by (kept in `{SHORT_BUDGET}/`)."
        )
    return [" ".join(lines), ""]


def render_results(
    results,
    analysis=None,
    figures=(),
    superseded=None,
    short_budget=None,
    earlier=None,
    ctce=None,
    sim_to_sim=None,
    history=(),
) -> str:
    """docs/RESULTS.md from the cell records (never typed by hand): the grid's `results`, then
    the earlier grid's (`earlier`, the fast preset with 3 seeds), older `superseded` cells and
    the strong grid's kept stages (`history`: pairs of records.Stage and its records); `ctce`
    and `sim_to_sim` are the records of the part beyond the paper (paper.beyond)."""
    earlier = earlier or {}
    lines = [
        "# Results: the paper's experiments, regenerated",
        "",
        "Generated by `python -m benchmarks.paper --report` from",
        "`benchmarks/results/paper/*.json`; do not edit by hand. Each cell: mean success (%) on",
        "the 100 fixed test layouts over its training seeds, with the 95% Student-t interval over",
        "seeds in brackets; the paper's number after the slash. Our physics is quasi-static, not",
        "ARGoS's dynamics, and the strong preset departs from the paper where docs/FIDELITY.md",
        "says, so equal numbers are not expected; the comparisons between methods are the point.",
        "",
        *_budget_lines(results),
        "## Table I: success with obstacles, 4 robots",
        "",
    ]
    columns = ["obstacles"] + [f"{a.upper()}-{m.upper()}" for a in ALGOS for m in ("ic", "gsp")]
    lines += _table(results, columns, _table1_rows())
    lines += ["", _scripted_line(results), ""]
    lines += [
        "The same cells on the 1000-layout set (another layout seed; one seed's score there",
        "carries about a third of the 100 layouts' sampling noise):",
        "",
    ]
    no_paper = [(o, row_cells, [None] * len(row_cells)) for o, row_cells, _ in _table1_rows()]
    lines += _table(results, columns, no_paper, "_1000")
    openings = [
        r["final_gate_opening"] for r in results.values() if r.get("final_gate_opening") is not None
    ]
    if openings:
        lines += [
            "",
            "Gate cells are tested at the 4 m opening; within the budget the curriculum (0.5 m",
            "narrower every 50 finished episodes from 9.7 m) reached "
            + (
                f"{min(openings):.1f} m"
                if min(openings) == max(openings)
                else f"{min(openings):.1f}-{max(openings):.1f} m"
            )
            + " when training stopped.",
        ]
    lines += ["", "## GK against IC and GSP, TD3, 4 robots", ""]
    methods = ["TD3-IC", "TD3-GK", "TD3-GSP"]
    gk_rows = [(o, [gk_comparison_cell(m, o) for m in METHODS], [None] * 3) for o in OBSTACLE_SETS]
    lines += _table(results, ["obstacles"] + methods, gk_rows)
    lines += ["", "On the 1000-layout set:", ""]
    lines += _table(results, ["obstacles"] + methods, gk_rows, "_1000")
    lines += ["", "## Table II: TD3 with failures, 8 robots", ""]
    table2 = [
        (o, [table2_cell(m, o) for m in METHODS], [PAPER_TABLE2[(o, m)] for m in METHODS])
        for o in ("2", "4")
    ]
    lines += _table(results, ["obstacles"] + methods, table2)
    failing = {k: v for k, v in results.items() if v["robots"] == 8 and v["failures"]}
    lines += ["", _scripted_line(failing, 8, "the scripted controller, 8 robots, same failures")]
    lines += [
        "",
        'The control: the same 8 robots without failures, which tells what "8 robots" costs',
        "apart from what the failures cost:",
        "",
    ]
    control = [
        (o, [table2_cell(m, o, False) for m in METHODS], [None] * 3) for o in CONTROL_OBSTACLES
    ]
    lines += _table(results, ["obstacles"] + methods, control)
    whole = {k: v for k, v in results.items() if v["robots"] == 8 and not v["failures"]}
    lines += ["", _scripted_line(whole, 8, "the scripted controller, 8 robots, no failures")]
    lines += _paper_budget_section(results)
    lines += claims_section(results, analysis)
    lines += _policy_analysis_section(analysis or {})
    lines += beyond_section(results, ctce or {}, sim_to_sim or {})
    lines += _differences_section(results)
    lines += _earlier_section(earlier, short_budget or {})
    lines += _superseded_section(results, earlier, superseded, history)
    lines += _figures_section(figures)
    lines += _cells_section(results)
    return "\n".join(lines) + "\n"


def _paper_budget_section(results):
    cells = [c for c in grid() if c["part"] == "paper_budget"]
    lines = [
        "",
        "## The paper's own setting at the paper's budget (2 cylinders)",
        "",
        "`--preset paper` (the paper's reward, wheel change bound, gamma, learning rates and",
        f"networks, one environment) for {_spaced(PAPER_BUDGET_TICKS)} ticks, the budget its",
        "epsilon schedule implies. These cells say whether the paper's reward learns when it",
        "gets that budget, and nothing more.",
        "",
        "| cell | seeds | success, 100 test layouts | 1000-layout set | per seed (100) |",
        "|---|---|---|---|---|",
    ]
    for c in cells:
        record = results.get(c["name"])
        per_seed = (
            " / ".join(f"{100 * v:.0f}" for v in record["per_seed"].values()) + "%"
            if record
            else "-"
        )
        lines.append(
            f"| {c['algo'].upper()}-{c['method'].upper()} | {c['seeds']} | {fmt(record)} | "
            f"{fmt(record, '_1000')} | {per_seed} |"
        )
    return lines


def _earlier_section(earlier, short_budget):
    """The earlier grid's questions beyond the tables, with its analyses of its checkpoints."""
    if not (earlier or short_budget):
        return []
    lines = [
        "",
        "## The earlier grid: the fast preset, 3 seeds",
        "",
        f"Kept in `{EARLIER}/`, {EARLIER_WHY}. Its tables stand beside the new numbers in the",
        "next section; these are its questions beyond the tables, not rerun with the strong",
        "preset.",
    ]
    if short_budget:
        lines += ["", *_short_budget_lines(short_budget)]
    lines += _reward_section(earlier) + _beyond_section(earlier)
    lines += _curve_lines(earlier)
    return lines


def _cells_section(results):
    lines = [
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
    busy = BusyNotes()
    for name, record in sorted(results.items()):
        lines.append(
            f"| {name} | {len(record['per_seed'])} | {record['train_wall_s']:.0f}"
            f"{busy.mark(record)} | `{from_scratch_command(record)}` |"
        )
    return lines + [line for note in busy.footnotes() for line in ("", note)]


def write_report(root):
    """docs/RESULTS.md, and the learning curves in the figures folder beside it; for another
    root (a scratch grid), its own RESULTS.md and figures/ inside it, never the docs'."""
    try:
        with open(ANALYSIS if root == ROOT else os.path.join(root, "paper_analysis.json")) as f:
            analysis = json.load(f)
    except (OSError, ValueError):
        analysis = {}
    results = load_results(root)
    results_md = RESULTS_MD if root == ROOT else os.path.join(root, "RESULTS.md")
    figures_dir = os.path.join(os.path.dirname(results_md), "figures")
    superseded = load_results(SUPERSEDED) if root == ROOT else {}
    short_budget = load_results(SHORT_BUDGET) if root == ROOT else {}
    history = [(s, load_results(s.folder)) for s in STRONG_HISTORY] if root == ROOT else []
    earlier = load_results(EARLIER) if root == ROOT else {}
    ctce = load_ctce() if root == ROOT else {}
    sim_to_sim = load_sim_to_sim() if root == ROOT else {}
    make_record_figures(results, figures_dir, earlier)
    text = render_results(
        results,
        analysis,
        existing_figures(figures_dir),
        superseded,
        short_budget,
        earlier,
        ctce,
        sim_to_sim,
        history,
    )
    write_text_atomically(results_md, text)
    if root == ROOT:  # the READMEs quote the grid's own files, never a scratch root's
        from benchmarks import readme_figures

        readme_figures.write_readmes()
