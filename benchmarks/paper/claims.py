"""The claims: how two cells stand against each other by their 95% intervals over seeds, and
the "Claims, from our numbers" section of docs/RESULTS.md (SPEC section 7)."""

import numpy as np

from benchmarks.paper.cells import ALGOS, OBSTACLE_SETS, cell, gk_comparison_cell, table2_cell
from benchmarks.paper.records import fmt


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


def claims_section(results, analysis=None):
    """The claims section: each pair the paper compares, separable or not."""
    lines = [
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
                    f"- {algo.upper()}, obstacles {obstacles}: {compare(gsp, ic, 'GSP', 'IC')}."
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
                    f"{compare(four[a], four[b], a.upper(), b.upper())}."
                )
    for obstacles in ("2", "4"):
        table2 = {m: results.get(table2_cell(m, obstacles)["name"]) for m in ("ic", "gk", "gsp")}
        for a, b in ordered:
            if table2[a] and table2[b]:
                lines.append(
                    f"- TD3, 8 robots with failures, obstacles {obstacles}: "
                    f"{compare(table2[a], table2[b], a.upper(), b.upper())}."
                )
    return lines
