"""The claims: how two cells stand against each other by their 95% intervals over seeds, and
the "Claims, from our numbers" section of docs/RESULTS.md (SPEC section 7).

Two cells are separable when their 95% Student-t intervals over seeds do not overlap (a cell
against the scripted controller: when the interval excludes its one number). That holds when

    |mean_a - mean_b| > t(n - 1) * (sd_a + sd_b) / sqrt(n)

with n seeds per cell and sd the seed-to-seed standard deviations, so at a pair's observed
spread one can say which difference n seeds would separate, and how many seeds the observed
difference needs. Both are reported where a pair is not separable: "not separable" then reads
as "equal" (a small difference that many seeds would need) or as "too few seeds".
"""

import numpy as np

from benchmarks.paper.cells import ALGOS, OBSTACLE_SETS, cell, gk_comparison_cell, table2_cell
from benchmarks.paper.records import ANALYSIS_SOURCE, fmt
from jaxswarm.evaluation import t975

# The seeds a grid cell trains (issue 13), at which the smallest separable difference is given.
PLANNED_SEEDS = 5
# "Seeds to separate" stops counting here.
MOST_SEEDS = 100
LAYOUT_SETS = (("", "100 test layouts"), ("_1000", "1000-layout set"))


def relation(a, b):
    """How cell a stands against cell b, by their 95% intervals."""
    if a["ci95"][0] > b["ci95"][1]:
        return "beats"
    if a["ci95"][1] < b["ci95"][0]:
        return "loses to"
    return "is not separable from"


def compare(a, b, a_name, b_name):
    """'A beats B (a vs b)': how cell a stands against cell b, by their 95% intervals."""
    return f"{a_name} {relation(a, b)} {b_name} ({fmt(a)} vs {fmt(b)})"


def seed_rates(record, layouts=""):
    """Per-seed success of a cell on a layout set ("" the 100 test layouts, "_1000" the 1000),
    or None when the cell was not evaluated there."""
    per_seed = record.get("per_seed" + layouts)
    return None if not per_seed else np.asarray(list(per_seed.values()), np.float64)


def _spread(rates):
    return float(rates.std(ddof=1)) if rates.size > 1 else 0.0


def separable_difference(spread_sum, seeds):
    """The smallest |difference| that `seeds` seeds per cell separate at these spreads."""
    if seeds < 2:
        return 0.0 if spread_sum == 0 else float("inf")
    return t975(seeds - 1) * spread_sum / np.sqrt(seeds)


def seeds_to_separate(difference, spread_sum):
    """How many seeds per cell would separate `difference` at these spreads (None: more than
    MOST_SEEDS, or no difference at all)."""
    for seeds in range(2, MOST_SEEDS + 1):
        if abs(difference) > separable_difference(spread_sum, seeds):
            return seeds
    return None


def separation(a, b, layouts=""):
    """Cell record a against cell record b, or against a fixed rate b (the scripted controller),
    on one layout set -> dict, or None when either side is missing there.

    Keys: difference (a - b, points), relation ("beats", "loses to", "is not separable from"),
    seeds (a's), smallest_separable (points, at PLANNED_SEEDS seeds), seeds_needed.
    """
    ra = seed_rates(a, layouts)
    if ra is None:
        return None
    if isinstance(b, dict):
        rb = seed_rates(b, layouts)
        if rb is None:
            return None
        mean_b, spread_b = rb.mean(), _spread(rb)
        # each cell's own interval half-width, as its stored ci95 has it
        margin_b = separable_difference(spread_b, rb.size)
    elif b is None:
        return None
    else:
        mean_b, spread_b, margin_b = float(b), 0.0, 0.0
    seeds = ra.size
    difference = ra.mean() - mean_b
    spread_sum = _spread(ra) + spread_b
    margin = separable_difference(_spread(ra), seeds) + margin_b
    if difference > margin:
        verdict = "beats"
    elif difference < -margin:
        verdict = "loses to"
    else:
        verdict = "is not separable from"
    return {
        "difference": 100 * difference,
        "relation": verdict,
        "seeds": int(seeds),
        "smallest_separable": 100 * separable_difference(spread_sum, PLANNED_SEEDS),
        "seeds_needed": seeds_to_separate(difference, spread_sum),
    }


def settings_differ(a, b):
    """The training settings, as dotted config fields, in which two cells' records differ
    besides the method: a pair trained with another reward or observation would compare those
    too, not only the methods. Only the run's own fields, the environment's and those of the
    algorithm it trains count (a TD3 cell's record carries DQN's learning rate as well); a
    field one record lacks, added to the config after that cell trained, is left out."""

    def fields(record):
        config = record.get("config", {}).get("config", {})
        flat = {}
        for key, value in config.items():
            if isinstance(value, dict):
                if key in ("env", config.get("algo")):
                    flat.update({f"{key}.{field}": v for field, v in value.items()})
            elif key != "method":
                flat[key] = value
        return flat

    fields_a, fields_b = fields(a), fields(b)
    return sorted(k for k in fields_a.keys() & fields_b.keys() if fields_a[k] != fields_b[k])


def claim_pairs(results):
    """(claim, label, a, b, a name, b name) for every pair SPEC section 7's claims compare whose
    cells have been run; b is a record, or the scripted controller's rates for claim 1."""
    pairs = []
    for obstacles in OBSTACLE_SETS:
        for algo in ALGOS:
            ic = results.get(cell("table1", algo, "ic", obstacles)["name"])
            if ic and ic.get("scripted_success_rate") is not None:
                scripted = {
                    layouts: ic.get("scripted_success_rate" + layouts) for layouts, _ in LAYOUT_SETS
                }
                label = f"{algo.upper()}, obstacles {obstacles}"
                pairs.append(("IC alone learns the task", label, ic, scripted, "IC", "scripted"))
    for obstacles in OBSTACLE_SETS:
        for algo in ALGOS:
            ic = results.get(cell("table1", algo, "ic", obstacles)["name"])
            gsp = results.get(cell("table1", algo, "gsp", obstacles)["name"])
            if ic and gsp:
                label = f"{algo.upper()}, obstacles {obstacles}"
                pairs.append(("GSP beats IC", label, gsp, ic, "GSP", "IC"))
    for obstacles in OBSTACLE_SETS:
        gk = results.get(gk_comparison_cell("gk", obstacles)["name"])
        gsp = results.get(gk_comparison_cell("gsp", obstacles)["name"])
        if gk and gsp:
            label = f"TD3, obstacles {obstacles}"
            pairs.append(("GSP matches or beats GK", label, gsp, gk, "GSP", "GK"))
    for failures, words in ((True, "8 robots with failures"), (False, "8 robots, no failures")):
        for obstacles in ("2", "4"):
            cells = {
                m: results.get(table2_cell(m, obstacles, failures)["name"]) for m in ("gk", "gsp")
            }
            if cells["gk"] and cells["gsp"]:
                label = f"TD3, {words}, obstacles {obstacles}"
                pairs.append(
                    ("GSP matches or beats GK", label, cells["gsp"], cells["gk"], "GSP", "GK")
                )
    return pairs


def _verdict(s):
    return "not run there" if s is None else f"{s['relation']} ({s['difference']:+.1f})"


def _power(s):
    if s is None or s["relation"] != "is not separable from":
        return "-", "-"
    needed = s["seeds_needed"]
    if needed is None and s["difference"] == 0:
        return f"{s['smallest_separable']:.1f}", "no difference to separate"
    return (
        f"{s['smallest_separable']:.1f}",
        f"more than {MOST_SEEDS}" if needed is None else str(needed),
    )


def claim_rows(results):
    """One dict per compared pair: its claim, label and the separation on each layout set."""
    rows = []
    for claim, label, a, b, a_name, b_name in claim_pairs(results):
        differ = []
        if isinstance(b, dict) and "per_seed" not in b:  # the scripted controller's rates
            by_set = {layouts: separation(a, b[layouts], layouts) for layouts, _ in LAYOUT_SETS}
        else:
            by_set = {layouts: separation(a, b, layouts) for layouts, _ in LAYOUT_SETS}
            differ = settings_differ(a, b)
        rows.append(
            {
                "claim": claim,
                "pair": f"{label}: {a_name} vs {b_name}",
                "separation": by_set,
                "settings_differ": differ,
            }
        )
    return rows


def compared(rows):
    """The rows whose two cells trained with the same settings but the method: the pairs a
    claim's count may use."""
    return [row for row in rows if not row["settings_differ"]]


def relation_counts(rows):
    """{claim: {relation: pairs}} over the rows a count may use (`compared`), in the rows'
    order, each pair judged on the 1000-layout set where its cells have it."""
    counts = {}
    for row in compared(rows):
        s = row["separation"]["_1000"] or row["separation"][""]
        by_relation = counts.setdefault(
            row["claim"], {"beats": 0, "loses to": 0, "is not separable from": 0}
        )
        by_relation[s["relation"]] += 1
    return counts


def left_out_sentence(rows):
    """'' or what the counts leave out: pairs whose cells trained with other settings."""
    left = [row for row in rows if row["settings_differ"]]
    if not left:
        return ""
    fields = sorted({field for row in left for field in row["settings_differ"]})
    return (
        f"{len(left)} pair{'s' if len(left) > 1 else ''} left out, whose cells trained with "
        f"other settings ({', '.join(fields)}) until the grid trains them again"
    )


def claims_section(results, analysis=None):
    """The claims section: each pair the paper compares, separable or not, and if not, what it
    would take."""
    rows = claim_rows(results)
    lines = [
        "",
        "## Claims, from our numbers",
        "",
        "Each claim of SPEC section 7, pair by pair: separable (the two 95% intervals over seeds",
        "do not overlap; against the scripted controller, the interval excludes its number) or",
        "not, with the difference of the means in points, on the 100 test layouts and on the",
        "1000-layout set (a third of the 100 layouts' sampling noise: what remains is mostly the",
        "seeds' own spread).",
        'Where the 1000-layout verdict is "not separable", the last two columns say what it',
        "would take, at that pair's observed seed-to-seed spread: the smallest difference that",
        f"{PLANNED_SEEDS} seeds per cell could separate, and how many seeds per cell would",
        "separate the observed difference.",
        "A pair whose cells trained with other settings besides the method (one cell not yet",
        "trained again after the preset changed) is listed with those settings, not counted.",
        "",
    ]
    if rows:
        lines += [
            "| claim | pair | 100 test layouts | 1000 layouts | smallest separable, "
            f"{PLANNED_SEEDS} seeds | seeds to separate |",
            "|---|---|---|---|---|---|",
        ]
        for row in rows:
            on_100, on_1000 = row["separation"][""], row["separation"]["_1000"]
            if row["settings_differ"]:
                differ = "trained with other " + ", ".join(row["settings_differ"])
                lines.append(f"| {row['claim']} | {row['pair']} | {differ} | {differ} | - | - |")
                continue
            smallest, needed = _power(on_1000 if on_1000 is not None else on_100)
            lines.append(
                f"| {row['claim']} | {row['pair']} | {_verdict(on_100)} | {_verdict(on_1000)} | "
                f"{smallest} | {needed} |"
            )
    else:
        lines.append("- No pair of the claims has been run yet.")
    lines += [""] + _summary_lines(results, rows, analysis or {})
    return lines


def _summary_lines(results, rows, analysis):
    """One line per claim: how many of its pairs hold, fail or cannot be told apart."""
    lines = []
    if left_out := left_out_sentence(rows):
        lines.append(f"- Not counted below: {left_out}.")
    for claim, counts in relation_counts(rows).items():
        lines.append(
            f"- {claim}: holds in {counts['beats']}, fails in {counts['loses to']}, not separable "
            f"in {counts['is not separable from']} of "
            f"{sum(counts.values())} pair(s) (on the 1000-layout set where the cells have it)."
        )
    differences = [
        100 * (gsp["success_rate"] - ic["success_rate"])
        for obstacles in OBSTACLE_SETS
        for algo in ALGOS
        if (ic := results.get(cell("table1", algo, "ic", obstacles)["name"]))
        and (gsp := results.get(cell("table1", algo, "gsp", obstacles)["name"]))
        and not settings_differ(gsp, ic)
    ]
    if differences:
        wins = sum(d > 0 for d in differences)
        lines.append(
            f"- Pooled: GSP's mean is above IC's in {wins} of {len(differences)} pairs, by "
            f"{np.mean(differences):+.0f} points on average (the paper: above in all 12)."
        )
    source = analysis.get("source", ANALYSIS_SOURCE)
    for name, by_size in analysis.get("transfer", {}).items():
        others = ", ".join(
            f"{n}: {100 * t['success_rate']:.0f}%" for n, t in by_size.items() if n != "4"
        )
        if "4" in by_size:
            lines.append(
                f"- Other swarm sizes ({source}): the 4-robot {name} policy (2 cylinders, "
                f"{100 * by_size['4']['success_rate']:.0f}% with 4 robots) runs with {others}."
            )
    # The paper's order with global information: GK above IC, with 4 robots and in Table II.
    gk_pairs = [(f"TD3, obstacles {o}", gk_comparison_cell, o) for o in OBSTACLE_SETS]
    gk_pairs += [
        (f"TD3, 8 robots with failures, obstacles {o}", table2_cell, o) for o in ("2", "4")
    ]
    for label, cell_of, obstacles in gk_pairs:
        gk, ic = (results.get(cell_of(m, obstacles)["name"]) for m in ("gk", "ic"))
        if gk and ic and (differ := settings_differ(gk, ic)):
            lines.append(
                f"- {label}: GK and IC not compared, trained with other {', '.join(differ)}."
            )
        elif gk and ic:
            lines.append(f"- {label}: {compare(gk, ic, 'GK', 'IC')}.")
    return lines
