"""The grid's records: where each cell's JSON lives, whether it is done, and reading them back.

A record is a cell (benchmarks.paper.cells) plus its results: per-seed success, interval,
training wall time, curve, command, config, device and versions (benchmarks.paper.running).
"""

import json
import os

from benchmarks.paper import cells

ROOT = os.path.join("benchmarks", "results", "paper")
# What benchmarks.paper.analyses found in the trained checkpoints (the report quotes it).
ANALYSIS = os.path.join("benchmarks", "results", "paper_analysis.json")
# Cells trained before a fix that changed what they measure, kept for comparison (never redone).
SUPERSEDED = os.path.join("benchmarks", "results", "paper_superseded")
# Cells run at a budget the grid no longer uses, kept as the reason it changed (Table II's).
SHORT_BUDGET = os.path.join("benchmarks", "results", "paper_short_budget")
SUPERSEDED_WHY = (
    "trained before the fixes of 2026-12-14: TD3's actor learning rate stopped halfway through "
    "its anneal (0.55 of the start, not 0.1), GK listed the others in index order rather than "
    "counter-clockwise from each robot, and Table II's failure draw was not yet the paper's"
)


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


def fmt(record):
    if record is None:
        return "not run"
    low, high = record["ci95"]
    return f"{100 * record['success_rate']:.0f} [{100 * low:.0f}, {100 * high:.0f}]"


def scripted_rates(results, robots=4):
    """The scripted controller's success per obstacle set, as evaluated beside the cells of
    `robots` robots (8-robot cells are Table II's, with failures)."""
    rates = {}
    for record in results.values():
        if record.get("scripted_success_rate") is not None and record["robots"] == robots:
            rates.setdefault(record["obstacles"], record["scripted_success_rate"])
    return {o: rates[o] for o in cells.OBSTACLE_SETS if o in rates}
