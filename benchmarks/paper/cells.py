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
METHODS = ("ic", "gk", "gsp")
# The grid trains the CLI's default preset (issue 12's) with 5 seeds a cell.
GRID_PRESET = "strong"
GRID_SEEDS = 5
# Hours of the 2-core machine the whole grid, paper-budget cells included, may take (issue 13).
GRID_BUDGET_HOURS = 12.0
# Training ticks per algorithm: the strong preset's own budget for DQN and DDQN, and a third of
# it for DDPG and TD3, whose update costs about three DQN ticks, so that the whole grid fits its
# 12 hours of the 2-core machine (estimate_seconds). At 30 000 ticks TD3-IC and DDPG-IC reached
# 92.9 and 94.4% on the validation layouts on 2 cylinders (benchmarks/README.md, lever table);
# the grid's cells at 20 000 show what the shorter budget costs.
GRID_TICKS = {"dqn": 60_000, "ddqn": 60_000, "ddpg": 20_000, "td3": 20_000}
# On the gate DQN and DDQN train half as long again: the curriculum reaches the final opening
# after about 34 000 ticks, and DQN-IC's scores were still rising at 60 000 (validation 79.8%
# there, 89.7% at 120 000 for the same seeds: strong-dqn-ic-gate-120k in benchmarks/README.md).
# 90 000 learned as much as 120 000 on the validation layouts (DDQN-GSP, seeds 0-2: 95.7%
# against 94.9%, strong-ddqn-gsp-gate-90k) and bring the gate's GSP cells within 20 minutes;
# the four cells retrained with them scored a point or two lower on the test sets.
GATE_TICKS = {"dqn": 90_000, "ddqn": 90_000}
# The gate's curriculum shrinks the opening every `gate_every` episodes (50 in the strong preset),
# which a 60 000-tick run finishes after about 34 000 ticks. A shorter run shrinks it that much
# faster, so that it too trains at the test opening at the end: table1-ddpg-ic-gate-n4 at
# 20 000 ticks with 50 ended at a 6.2 m opening and never saw the 4 m one it is scored on; with
# 17 it reached 4 m after 14 000 ticks.
GATE_EVERY_TICKS = 60_000


def gate_every(ticks, preset_every=50):
    """Episodes between the gate's shrinks for a run of `ticks` (the preset's own from
    GATE_EVERY_TICKS on)."""
    if ticks >= GATE_EVERY_TICKS:
        return preset_every
    return max(1, round(preset_every * ticks / GATE_EVERY_TICKS))


# Chunks between the strong preset's scorings on the selection layouts (`select_every`): ten a
# run at GRID_TICKS, so DDPG and TD3, with a third of the ticks, are scored every chunk.
SELECT_EVERY_CHUNKS = {"dqn": 3, "ddqn": 3, "ddpg": 1, "td3": 1}
# With 8 robots (Table II and its control) a scored episode costs 2.5 times one with 4
# (SECONDS_PER_SCORED_EPISODE), and scorings were 56 to 59% of those cells' minutes, most of them
# the selection's; those cells score the selection layouts from half their ticks on
# (`select_from`), which brings the grid within its 12 hours. Scored after every chunk, each of
# their 45 seeds chose a policy of tick 10 000 or later (benchmarks/results/
# paper_8_robots_every_chunk/), so where training repeats, the same policies are chosen. Every
# other chunk instead would have cost as much and did not keep them: control-td3-ic-2-n8's seed 0
# then chose tick 12 000 (benchmarks/results/paper_8_robots_every_other_chunk/).
SELECT_FROM_SHARE = {8: 0.5}
# Chunks between the greedy test evaluations of the time-to-learn curves (`eval_every`).
EVAL_EVERY_CHUNKS = 3
# The paper's own setting (`--preset paper`, one environment) at the budget its epsilon schedule
# implies: 1e-6 per step from 1 to 0.01 is about a million learning iterations.
PAPER_BUDGET_TICKS = 1_000_000
# Seconds per training tick of one seed on the 2-core machine, by preset, algorithm and method, the
# training loop alone (its scorings are SECONDS_PER_SCORED_EPISODE's; compile is the estimate's
# 60 s). The strong preset's DQN family from the six Table I DQN cells, trained alone at one commit
# on 2026-12-21 and 22 (3825 s in all, less their scorings at SECONDS_PER_SCORED_EPISODE; GSP 1.45
# times IC, as the estimate had it); its DDPG family from the chunks' own times (`chunk_s`) of the
# TD3 cells retrained alone on 2026-12-22 (benchmarks/results/paper_metrics/: IC 507 to 532 s for
# 5 x 20k ticks, GK and GSP 582 to 644), which do not depend on the robots; the fast preset's as
# fitted before with its scorings in, less the quarter they were reckoned at; the paper preset's
# from benchmarks.train_throughput on a quiet machine (2026-12-18, one environment, one seed
# unvmapped as the CLI runs it: DQN-IC 4,269 ticks/s, TD3-IC 376, TD3-GSP 197), except its DQN
# family's GSP, measured on the two paper-budget GSP cells that trained with nothing beside them
# (paper_budget-dqn-gsp-2-n4 and paper_budget-ddqn-gsp-2-n4: 3386 and 3269 s for 1 000 000 ticks,
# their few scorings included; the benchmark's 420 ticks/s gave 41 min a cell). The benchmark's
# rates are the cores' fast phase; in their slow one the same programs run about 1.45 times slower
# (benchmarks/README.md, "Training throughput"). DDQN has rows of its own where it was measured
# apart (its update also evaluates the online network at the next observations): the strong
# preset's from the chunks' own times of its six Table I cells, each trained alone on 2026-12-22
# or 23 (benchmarks/results/paper_metrics/: IC 1381 s and GSP 2042 s for 1 200 000 ticks each),
# about 1.5 times the DQN rows. Part of that may be the machine's day: the DQN cells' own times
# per tick, reckoned the same way, spread threefold (IC on 4 cylinders, 2026-12-21, the fastest).
# Elsewhere an algorithm takes its family's row.
SECONDS_PER_TICK = {
    ("strong", "dqn", "ic"): 0.00076,
    ("strong", "dqn", "gsp"): 0.0011,
    ("strong", "ddqn", "ic"): 0.00115,
    ("strong", "ddqn", "gsp"): 0.0017,
    ("strong", "ddpg", "ic"): 0.0053,
    ("strong", "ddpg", "gsp"): 0.0062,
    ("fast", "dqn", "ic"): 0.0015,
    ("fast", "dqn", "gsp"): 0.0019,
    ("fast", "ddpg", "ic"): 0.0053,
    ("fast", "ddpg", "gsp"): 0.0060,
    ("paper", "dqn", "ic"): 0.00023,
    ("paper", "dqn", "gsp"): 0.0033,
    ("paper", "ddpg", "ic"): 0.0027,
    ("paper", "ddpg", "gsp"): 0.0051,
}
# Seconds to play one greedy episode of a scoring (selection, test or 1000 layouts), by algorithm
# family and robots, measured alone on the grid's cells as (cell wall time - its chunks' `chunk_s`)
# / the episodes its scorings played (scored_episodes, with the scripted controller's). A scoring
# plays each layout until it ends, so a policy that fails often costs more; with 8 robots every tick
# casts twice the rays against twice the robots. DQN family, 4 robots: the earlier runs of
# table1-dqn-ic-4-n4 and table1-dqn-gsp-4-n4 (135 and 146 s for 5 x 3000 episodes, the final scores
# left out; the cells' records now are of later runs). DDPG family, 4 robots: table1-td3-ic-2-n4
# retrained on 2026-12-22 (314 s for 20 200); 8 robots: the six Table II TD3 cells retrained the
# same day (727 to 886 s, 56 to 59% of each cell).
SECONDS_PER_SCORED_EPISODE = {("dqn", 4): 0.0093, ("ddpg", 4): 0.0155, ("ddpg", 8): 0.039}
# What each scoring plays (jaxswarm.config.TrainConfig.select_layouts, the CLI's --eval-episodes
# and --eval-large) and the chunk between scorings (TrainConfig.chunk_ticks).
SELECT_LAYOUTS, TEST_LAYOUTS, LARGE_LAYOUTS, CHUNK_TICKS = 200, 100, 1000, 2000
# Table II's cells (8 robots, failures) and their control (8 robots, none) train this many
# times their algorithm's grid ticks.
TABLE2_BUDGET = 1
# The control runs on 2 cylinders, where the earlier grid saw failures cost the most; on 4
# cylinders too would take the grid past its 12 hours.
CONTROL_OBSTACLES = ("2",)


def grid_ticks(algo, obstacles):
    """Training ticks per seed of a grid cell with this algorithm on these obstacles."""
    if obstacles == "gate":
        return GATE_TICKS.get(algo, GRID_TICKS[algo])
    return GRID_TICKS[algo]


def cell(
    part,
    algo,
    method,
    obstacles,
    robots=4,
    failures=False,
    extra=None,
    budget=1,
    preset=GRID_PRESET,
    seeds=GRID_SEEDS,
    ticks=None,
):
    """One grid cell: `ticks` training ticks per seed (default: grid_ticks x budget)."""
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
        "seeds": seeds,
        "ticks": grid_ticks(algo, obstacles) * budget if ticks is None else ticks,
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
        for method in METHODS:
            cells.append(table2_cell(method, obstacles))
    for obstacles in CONTROL_OBSTACLES:
        for method in METHODS:
            cells.append(table2_cell(method, obstacles, failures=False))
    return cells + paper_budget_cells()


def paper_budget_cells():
    """The paper's preset at its own budget, 2 cylinders: does its reward learn given the time?
    IC with 3 seeds; GSP, whose paper-size network costs ten DQN updates, with 1."""
    return [
        cell(
            "paper_budget", algo, method, "2", preset="paper", seeds=seeds, ticks=PAPER_BUDGET_TICKS
        )
        for algo in ("dqn", "ddqn")
        for method, seeds in (("ic", 3), ("gsp", 1))
    ]


# The earlier grid (fast preset, 36k ticks, 3 seeds) is kept, not rerun: benchmarks.paper.records.
EARLIER_TICKS, EARLIER_SEEDS = 36_000, 3


def earlier_grid():
    """The earlier grid's questions beyond the tables, TD3 with the fast preset: GSP trained by
    regression, the paper's reward, and TD3's additions to DDPG taken away one at a time."""
    earlier = dict(preset="fast", seeds=EARLIER_SEEDS, ticks=EARLIER_TICKS)
    cells = [cell("beyond", "td3", "gsp", "2", extra={"gsp.mode": "mse"}, **earlier)]
    # The paper's own reward beside the push reward the grid used (only the reward differs).
    for method in ("ic", "gsp"):
        cells.append(cell("reward", "td3", method, "2", extra={"env.reward": "paper"}, **earlier))
    extras = TD3_ABLATIONS.values()
    return cells + [cell("ablation", "td3", "ic", "4", extra=x, **earlier) for x in extras]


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


def table2_cell(method, obstacles, failures=True):
    """Table II's TD3 cell with 8 robots and failures, or its control without failures (which
    tells "8 robots" apart from "failures")."""
    part = "table2" if failures else "control"
    return cell(part, "td3", method, obstacles, 8, failures, budget=TABLE2_BUDGET)


def select_from(c, ticks):
    """The tick from which a run of cell c for `ticks` scores the selection layouts."""
    return int(ticks * SELECT_FROM_SHARE.get(c["robots"], 0.0))


def scoring_every(chunks, algo, ticks):
    """Chunks between scorings of a run of `ticks`: `chunks` at its algorithm's GRID_TICKS, and
    as many scorings, not more, in a run k times as long (the gate's, the paper budget's), since
    an evaluation costs the same whenever it comes: k rounded up, so the gate's 1.5 times the
    grid's ticks are scored every 6 chunks, not every 3."""
    if not isinstance(ticks, int):  # an old record's command with its ticks unknown
        return chunks
    return chunks * max(1, -(-ticks // GRID_TICKS[algo]))


def cell_ticks(c, ticks=None):
    """The training ticks of cell c: its own, or `ticks` times its budget when given (a
    scratch grid's override)."""
    if ticks is None:
        return c["ticks"]
    return ticks * c.get("budget", 1)


def cell_seeds(c, seeds=None):
    """The seeds cell c trains: its own, or `seeds` when given (a scratch grid's override)."""
    return c.get("seeds", GRID_SEEDS) if seeds is None else seeds


PARTS = ("table1", "gk", "table2", "control", "paper_budget")
# The earlier grid's parts (the fast preset, 3 seeds), kept in its own folder, not rerun.
EARLIER_PARTS = ("beyond", "reward", "ablation")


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


def scored_episodes(c, ticks=None):
    """Greedy episodes a seed of cell c plays in its scorings: the test layouts every few chunks
    (for the curves), the strong preset's selection layouts, and the final test, 1000-layout
    and (when it selects) last-iterate scores."""
    cell = cell_ticks(c, ticks)
    chunks = max(1, cell // CHUNK_TICKS)

    def times(every, first=1):
        """Scorings every `every` chunks from chunk `first` on, and one after the last chunk."""
        return len({k for k in range(max(first, 1), chunks + 1) if k % every == 0} | {chunks})

    played = times(scoring_every(EVAL_EVERY_CHUNKS, c["algo"], cell)) * TEST_LAYOUTS
    played += TEST_LAYOUTS + LARGE_LAYOUTS
    if c["preset"] == "strong":
        every = scoring_every(SELECT_EVERY_CHUNKS[c["algo"]], c["algo"], cell)
        first = -(-select_from(c, cell) // CHUNK_TICKS)  # the first chunk ending at or past it
        played += times(every, first) * SELECT_LAYOUTS + TEST_LAYOUTS
    return played


def estimate_seconds(c, ticks=None, seeds=None):
    """Wall seconds of training cell c on the 2-core machine (seeds one after another): the
    training loop, its scorings, the scripted controller's scores beside them, and compiling."""
    family = "dqn" if c["algo"] in ("dqn", "ddqn") else "ddpg"
    method = "gsp" if c["method"] == "gsp" else "ic"
    per_tick = SECONDS_PER_TICK.get(
        (c["preset"], c["algo"], method), SECONDS_PER_TICK[(c["preset"], family, method)]
    )
    seeds = cell_seeds(c, seeds)
    episodes = scored_episodes(c, ticks) * seeds + TEST_LAYOUTS + LARGE_LAYOUTS
    scoring = episodes * SECONDS_PER_SCORED_EPISODE[(family, c["robots"])]
    return per_tick * cell_ticks(c, ticks) * seeds + scoring + 60.0


def estimate_hours(chosen):
    """Estimated hours of training the cells `chosen` one after another (estimate_seconds)."""
    return sum(estimate_seconds(c) for c in chosen) / 3600
