"""The grid's cells: the paper's numbers, the parts of the grid and what each cell trains.

A cell is a plain dict (name, part, algo, method, obstacles, robots, failures, extra, budget,
preset); its name is its file's. Adding a cell means adding it to `grid()` here, nothing else.
"""

import fnmatch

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
