"""The grid's records: where each cell's JSON lives, whether it is done, and reading them back.

A record is a cell (benchmarks.paper.cells) plus its results: per-seed success, interval,
training wall time, curve, command, config, device and versions (benchmarks.paper.running).
"""

import dataclasses
import json
import os

from benchmarks.paper import cells

ROOT = os.path.join("benchmarks", "results", "paper")
# What benchmarks.paper.analyses found in the trained checkpoints (the report quotes it).
ANALYSIS = os.path.join("benchmarks", "results", "paper_analysis.json")
# Where the analyses in that file came from when it does not say (it predates the "source" key).
ANALYSIS_SOURCE = "the earlier grid's TD3 cells (fast preset, 3 seeds)"
# Cells trained before a fix that changed what they measure, kept for comparison (never redone).
SUPERSEDED = os.path.join("benchmarks", "results", "paper_superseded")
# The earlier grid: the fast preset, 36k ticks and 3 seeds a cell, superseded by the grid of
# issue 13 (the strong preset, 5 seeds); its questions beyond the tables are not rerun.
EARLIER = os.path.join("benchmarks", "results", "paper_fast_3_seeds")
EARLIER_WHY = (
    "trained with the fast preset, 36 000 ticks and 3 seeds a cell; with policies that swung "
    "between 20% and 90% its intervals were mostly too wide to separate any pair (the grid above "
    "redoes its tables with the strong preset and 5 seeds)"
)
# The strong preset's TD3 cells from before it turned TD3's learning-rate anneal off (2026-12-17).
TD3_ANNEALED = os.path.join("benchmarks", "results", "paper_strong_td3_annealed")
TD3_ANNEALED_WHY = (
    "trained with the strong preset while it still annealed TD3's learning rates to a tenth; "
    "TD3 was still learning when they fell, and seeds collapsed (down to 20%), so the strong "
    "preset now keeps them constant (`td3.lr_anneal`, docs/FIDELITY.md) and the grid reruns them"
)
# The strong preset's cells from before it chose each seed's policy on the selection layouts
# (2026-12-17): their result was the last iterate. The scorings leave training alone, so a rerun
# cell's `per_seed_last_iterate` repeats these cells' `per_seed` where the code they trained with
# is unchanged (TD3-IC on 2 cylinders); cells trained before later fixes to the step differ.
LAST_ITERATE = os.path.join("benchmarks", "results", "paper_strong_last_iterate")
LAST_ITERATE_WHY = (
    "trained with the strong preset when a run's result was its last iterate; greedy policies "
    "swung between evaluations (TD3-IC on 2 cylinders: a seed at 91% fell to 43% over its last "
    "2000 ticks), so the strong preset now keeps each seed's best greedy policy on 200 selection "
    "layouts (`select_every`, docs/FIDELITY.md) and the grid reruns them"
)

# The strong preset's DDPG and TD3 cells on the gate from before their curriculum was paced to
# their 20 000 ticks (2026-12-18).
GATE_UNFINISHED = os.path.join("benchmarks", "results", "paper_strong_gate_unfinished")
GATE_UNFINISHED_WHY = (
    "trained for 20 000 ticks with the gate's curriculum paced for 60 000 (a shrink every 50 "
    "episodes): DDPG-IC's training ended at a 6.2 m opening and never saw the 4 m one it is "
    "scored on, so runs shorter than 60 000 ticks now shrink the gate proportionally faster "
    "(`benchmarks.paper.cells.gate_every`) and the grid reruns them"
)

# The strong preset's DQN cells from before it raised DQN's learning rate to 1e-3 (2026-12-20).
DQN_SLOW_LR = os.path.join("benchmarks", "results", "paper_strong_dqn_lr3e4")
DQN_SLOW_LR_WHY = (
    "trained with the strong preset while it gave DQN a learning rate of 3e-4; 1e-3 lifted every "
    "seed of DQN-IC on 4 cylinders and the gate on the validation layouts (benchmarks/README.md, "
    '"Learning levers"), so the strong preset now gives DQN 1e-3 and the grid reruns them'
)

# The strong preset's DDQN cells from before it gave DDQN DQN's learning rate of 1e-3
# (2026-12-22); the grid moves each here as it retrains it.
DDQN_SLOW_LR = os.path.join("benchmarks", "results", "paper_strong_ddqn_lr3e4")
DDQN_SLOW_LR_WHY = (
    "trained with the strong preset while it gave DDQN a learning rate of 3e-4; 1e-3 lifted "
    "every seed of DDQN-IC on 4 cylinders and two of three on the gate on the validation layouts "
    '(benchmarks/README.md, "Learning levers"), so the strong preset now gives DDQN 1e-3, as '
    "DQN, and the grid reruns them"
)

# The strong preset's TD3 cells from before it added the actor hinge (2026-12-22); the grid
# moves each here as it retrains it.
TD3_NO_HINGE = os.path.join("benchmarks", "results", "paper_strong_td3_no_hinge")
TD3_NO_HINGE_WHY = (
    "trained with the strong preset before it added a hinge on TD3's pre-tanh actions past 3 "
    "(`td3.actor_preactivation_penalty`, docs/FIDELITY.md): a TD3-GSP seed with 8 robots and "
    "failures held every action at the wheel bound and scored 0%, and with the hinge it learns, "
    "so the grid reruns them"
)

# Cells whose settings are today's but whose training minutes were 1.3 to 2.7 times the estimate;
# the grid retrains each alone and moves its earlier record here, so that the grid's total
# measures a quiet machine.
BUSY_MINUTES = os.path.join("benchmarks", "results", "paper_busy_minutes")
BUSY_MINUTES_WHY = (
    "trained with the strong preset's settings of today, but their training minutes were 1.3 to "
    "2.7 times `python -m benchmarks.paper --list`'s estimate, so the grid retrains them alone "
    "for its total of training time. Five DDPG and TD3 cells first (their `train_wall_note` says "
    "what ran beside them, where one was written: DDPG-IC on 2 cylinders and TD3-GK with 8 robots "
    "have none, and retrained alone they took 0.92 and 0.91 times the estimate; the DDPG cells "
    "trained on the code of 2026-12-18, the TD3 cell on that of 2026-12-22), then the four DDQN "
    "cells on 4 cylinders and the gate: those on 4 cylinders, with a note, took 515 and 680 s "
    "alone against 835 and 910; those on the gate, without one, 1044 and 1401 s against 1057 and "
    "1414, so for them the estimate was short, not the machine busy (DDQN has had rates of its "
    "own in the estimate since)"
)

# The 8-robot cells (Table II and its control) from before they scored the selection layouts
# from half their ticks on (2026-12-23); the grid moves each here as it retrains it.
EIGHT_ROBOTS_EVERY_CHUNK = os.path.join("benchmarks", "results", "paper_8_robots_every_chunk")
EIGHT_ROBOTS_EVERY_CHUNK_WHY = (
    "trained with today's settings but scored on the selection layouts after every chunk; with "
    "8 robots those scorings were most of a cell's minutes, and the grid came to 12.2 h against "
    "its 12, so the 8-robot cells now score them from half their ticks on (`select_from`, "
    "`benchmarks.paper.cells.SELECT_FROM_SHARE`), where every one of these cells' seeds found "
    "its policy, and the grid reruns them"
)
# The plan tried first for the same minutes: scoring every other chunk.
EIGHT_ROBOTS_EVERY_OTHER_CHUNK = os.path.join(
    "benchmarks", "results", "paper_8_robots_every_other_chunk"
)
EIGHT_ROBOTS_EVERY_OTHER_CHUNK_WHY = (
    "trained with the selection layouts scored every other chunk instead of every one, for the "
    "same minutes as scoring from half the ticks on; with half the candidates, seeds chose "
    "other policies than every chunk's (seed 0 one of tick 12 000, 4.8 points lower on the 1000 "
    "layouts), so the plan scores every chunk of the second half instead"
)

# The strong preset's cells from before it measured progress along the shortest path round the
# cylinders and showed the policy linear readings (2026-12-24); the grid moves each here as it
# retrains it.
STRAIGHT_ROUTE = os.path.join("benchmarks", "results", "paper_strong_straight_route")
STRAIGHT_ROUTE_WHY = (
    "trained with the strong preset while its progress and push went straight at the goal past "
    "every cylinder (through the gate's opening only) and the policy saw the ARGoS readings; "
    "along the shortest path round the cylinders, with linear readings for the policy, DQN-IC "
    "on 4 cylinders rose 1.75 points over ten seeds on the validation layouts and the 2-cylinder "
    'cells checked rose too (benchmarks/README.md, "Learning levers"), so the strong preset now '
    "trains so (`env.progress_route`, `env.observed_proximity`, docs/FIDELITY.md) and the grid "
    "reruns them"
)

# TD3's cells from while the strong preset gave it the shortest path's progress (2026-12-24);
# the grid moves each here as it retrains it.
TD3_SHORTEST_PATH = os.path.join("benchmarks", "results", "paper_strong_td3_shortest_path")
TD3_SHORTEST_PATH_WHY = (
    "trained with TD3's progress and push measured along the shortest path round the "
    "cylinders; on 4 cylinders both TD3 cells fell below the scripted controller with it, and "
    "on the validation layouts TD3-GSP did 8.3 points better over three seeds with the route "
    "straight at the goal and through the gate's opening (`strong-td3-gsp-4-gate-route` in "
    "benchmarks/README.md's learning levers), so the strong preset gives TD3 that route again "
    "(`config._STRONG_PER_ALGO`) and the grid reruns them"
)

# The strong preset's GSP cells from while GSP learned from batches of 256 (until 2026-12-25);
# the grid moves each here as it retrains it.
GSP_BATCH_256 = os.path.join("benchmarks", "results", "paper_strong_gsp_batch256")
GSP_BATCH_256_WHY = (
    "trained while the GSP network learned from batches of 256; with the paper's 100 the "
    "default run's five seeds (DDQN-GSP, 2 cylinders) scored the same on the validation "
    "layouts (97.0% against 96.9%, paired +0.1, standard error 0.4), and a chunk took a fifth "
    "less time (`strong-ddqn-gsp-2-gspbatch100` in benchmarks/README.md's learning levers; "
    "`python -m benchmarks.gsp_cost`), so the strong preset now gives GSP batches of 100 "
    "(`gsp.batch_size`) and the grid reruns them"
)

# The DQN and DDQN gate cells from while the grid trained them 120 000 ticks (until
# 2026-12-25); the grid moves each here as it retrains it.
GATE_120K = os.path.join("benchmarks", "results", "paper_strong_gate_120k")
GATE_120K_WHY = (
    "trained for 120 000 ticks; on the validation layouts DDQN-GSP learned as much in 90 000 "
    "(seeds 0-2: 95.7% against 94.9%, `strong-ddqn-gsp-gate-90k` in benchmarks/README.md's "
    "learning levers), and at 120 000 the gate's GSP cells took over 20 minutes, so the grid's "
    "DQN and DDQN gate cells now train 90 000 ticks (`benchmarks.paper.cells.GATE_TICKS`) and "
    "the grid reruns them"
)


# DDPG's GSP cells from while the strong preset gave DDPG's GSP network batches of 100 too
# (2026-12-25); the grid moves each here as it retrains it, or restores its batch-256 record.
DDPG_GSP_BATCH_100 = os.path.join("benchmarks", "results", "paper_strong_ddpg_gsp_batch100")
DDPG_GSP_BATCH_100_WHY = (
    "trained while DDPG's GSP network learned from batches of 100 as every other algorithm's; "
    "two of DDPG-GSP's five seeds on 4 cylinders collapsed with them, and on the validation "
    "layouts the five scored 84.1% at 256 against 76.8% at 100 (paired +7.2, standard error "
    "4.0, `strong-ddpg-gsp-4-gspbatch256` and `-s34` in benchmarks/README.md's learning "
    "levers), so the strong preset gives DDPG's GSP network batches of 256 again "
    "(`config._STRONG_PER_ALGO`); the lever's five seeds repeated the cell's batch-256 record "
    "exactly, and the grid restored it"
)


# TD3's cells from while the strong preset explored with Gaussian noise of 0.2 of the bound
# (until 2026-12-25); the grid moves each here as it retrains it.
TD3_STD_02 = os.path.join("benchmarks", "results", "paper_strong_td3_std02")
TD3_STD_02_WHY = (
    "trained while TD3 explored with Gaussian noise of 0.2 of the wheel bound; with 0.3 TD3-GSP "
    "on 4 cylinders scored 86.2% on the validation layouts against 81.1% for the same five "
    "seeds (paired +5.1, standard error 1.8, every seed ahead: `strong-td3-gsp-4-std03` in "
    "benchmarks/README.md's learning levers), and learned sooner, so the strong preset now "
    "gives TD3 0.3 (`td3.gaussian_std`) and the grid reruns them"
)


@dataclasses.dataclass(frozen=True)
class Stage:
    """A step of the strong grid's history: cells kept in `folder`, shown in their own column
    of RESULTS.md's history table, oldest first."""

    folder: str
    column: str  # the history table's header
    label: str  # how the sentence before the table names it
    why: str


STRONG_HISTORY = (
    Stage(TD3_ANNEALED, "strong, TD3 annealed (5 seeds)", "TD3 annealed", TD3_ANNEALED_WHY),
    Stage(LAST_ITERATE, "strong, last iterate (5 seeds)", "Last iterate", LAST_ITERATE_WHY),
    Stage(
        GATE_UNFINISHED,
        "strong, gate curriculum unfinished (5 seeds)",
        "Gate curriculum unfinished",
        GATE_UNFINISHED_WHY,
    ),
    Stage(DQN_SLOW_LR, "strong, DQN at 3e-4 (5 seeds)", "DQN at 3e-4", DQN_SLOW_LR_WHY),
    Stage(
        TD3_NO_HINGE,
        "strong, TD3 without the hinge (5 seeds)",
        "TD3 without the hinge",
        TD3_NO_HINGE_WHY,
    ),
    Stage(DDQN_SLOW_LR, "strong, DDQN at 3e-4 (5 seeds)", "DDQN at 3e-4", DDQN_SLOW_LR_WHY),
    Stage(
        BUSY_MINUTES,
        "strong, timed beside other work (5 seeds)",
        "Timed beside other work",
        BUSY_MINUTES_WHY,
    ),
    Stage(
        EIGHT_ROBOTS_EVERY_CHUNK,
        "strong, 8 robots selected every chunk (5 seeds)",
        "8 robots selected every chunk",
        EIGHT_ROBOTS_EVERY_CHUNK_WHY,
    ),
    Stage(
        EIGHT_ROBOTS_EVERY_OTHER_CHUNK,
        "strong, 8 robots selected every other chunk (5 seeds)",
        "8 robots selected every other chunk",
        EIGHT_ROBOTS_EVERY_OTHER_CHUNK_WHY,
    ),
    Stage(
        STRAIGHT_ROUTE,
        "strong, straight route (5 seeds)",
        "Straight route",
        STRAIGHT_ROUTE_WHY,
    ),
    Stage(
        TD3_SHORTEST_PATH,
        "strong, TD3 along the shortest path (5 seeds)",
        "TD3 along the shortest path",
        TD3_SHORTEST_PATH_WHY,
    ),
    Stage(GSP_BATCH_256, "strong, GSP batch 256 (5 seeds)", "GSP batch 256", GSP_BATCH_256_WHY),
    Stage(
        GATE_120K, "strong, gate at 120 000 ticks (5 seeds)", "Gate at 120 000 ticks", GATE_120K_WHY
    ),
    Stage(
        DDPG_GSP_BATCH_100,
        "strong, DDPG's GSP batch 100 (5 seeds)",
        "DDPG's GSP batch 100",
        DDPG_GSP_BATCH_100_WHY,
    ),
    Stage(
        TD3_STD_02, "strong, TD3 exploring at 0.2 (5 seeds)", "TD3 exploring at 0.2", TD3_STD_02_WHY
    ),
)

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


def pace(results, cells_run):
    """Measured training seconds of the cells of `cells_run` that have a record, over their
    estimates (cells.estimate_seconds): -> (cells counted, ratio), ratio None when none has run.
    A cell timed beside other work (its record has a `train_wall_note`) says nothing about the
    grid's own pace and is left out. The machine's speed has varied about 3x between days."""
    done = [
        c
        for c in cells_run
        if "train_wall_s" in results.get(c["name"], {})
        and not results[c["name"]].get("train_wall_note")
    ]
    if not done:
        return 0, None
    measured = sum(results[c["name"]]["train_wall_s"] for c in done)
    return len(done), measured / sum(cells.estimate_seconds(c) for c in done)


def fmt(record, layouts=""):
    """ "mean [low, high]" in percent on a layout set ("" the 100 test layouts, whole points;
    "_1000" the 1000-layout set, one decimal), or why there is no number."""
    if record is None:
        return "not run"
    if "success_rate" + layouts not in record:
        return "not evaluated"
    low, high = record["ci95" + layouts]
    digits = 1 if layouts else 0
    rate = record["success_rate" + layouts]
    return f"{100 * rate:.{digits}f} [{100 * low:.{digits}f}, {100 * high:.{digits}f}]"


def scripted_rates(results, robots=4, layouts="", failures=None):
    """The scripted controller's success per obstacle set on a layout set, as evaluated beside
    the cells of `robots` robots (and, when given, with or without failures)."""
    rates = {}
    key = "scripted_success_rate" + layouts
    for record in results.values():
        if record.get(key) is None or record["robots"] != robots:
            continue
        if failures is None or record["failures"] == failures:
            rates.setdefault(record["obstacles"], record[key])
    return {o: rates[o] for o in cells.OBSTACLE_SETS if o in rates}


class BusyNotes:
    """Numbered footnotes for the cells whose wall time was measured beside other work: `mark`
    gives a record's " (k)" (empty for a quiet one), records with the same note share its
    number, and `footnotes` lists them as "(k) note." lines in the order they were first marked."""

    def __init__(self):
        self.notes = []

    def mark(self, record):
        note = record.get("train_wall_note")
        if not note:
            return ""
        if note not in self.notes:
            self.notes.append(note)
        return f" ({self.notes.index(note) + 1})"

    def footnotes(self):
        return [f"({i + 1}) {note}." for i, note in enumerate(self.notes)]


def learner_changes(record):
    """{field: (the cell's value, the preset's value now)} for the fields of the cell's learner
    that its preset has changed since the cell trained. A field the cell's record lacks was added
    after it trained, and the code before it did what the field's default does, so it counts as
    that default; a field the preset no longer has is left out."""
    return _preset_changes(record, record["algo"], lambda config: config.learner)


def gsp_changes(record):
    """As `learner_changes`, for the GSP network of a GSP cell (other methods train none)."""
    if record.get("method") != "gsp":
        return {}
    return _preset_changes(record, "gsp", lambda config: config.gsp)


def ticks_changes(record):
    """{"ticks": (the cell's ticks, the grid's now)} where the grid has changed the training
    ticks of the record's cell since it trained (the gate's DQN and DDQN cells on 2026-12-25);
    {} for a cell the grid no longer has or a record without its ticks."""
    planned = {c["name"]: c["ticks"] for c in cells.grid()}.get(record.get("name"))
    trained = record.get("ticks")
    if planned is None or trained is None or trained == planned:
        return {}
    return {"ticks": (trained, planned)}


def _preset_changes(record, section, part_of):
    """`changed_fields` of the record's config section `section` against `part_of` the config
    its preset makes today for the record's algorithm; {} for a record without either."""
    from jaxswarm.config import PRESETS  # here: reading records needs JAX only for this

    preset = record.get("preset")
    trained = record.get("config", {}).get("config", {}).get(section)
    if preset not in PRESETS or not trained:
        return {}
    return changed_fields(trained, part_of(PRESETS[preset](algo=record["algo"])))


def changed_fields(trained: dict, config) -> dict:
    """{field: (the record's value, `config`'s)} where a record's JSON config (`trained`, one
    level) differs from a config dataclass today. A field the record lacks counts as its
    default (the code before the field did what its default does); one `config` no longer has
    is left out."""
    defaults = {
        f.name: f.default
        for f in dataclasses.fields(config)
        if f.default is not dataclasses.MISSING
    }
    # tuples as the JSON's lists
    now, defaults = json.loads(json.dumps([dataclasses.asdict(config), defaults]))
    was = {k: trained.get(k, defaults.get(k)) for k in now if k in trained or k in defaults}
    return {k: (v, now[k]) for k, v in was.items() if v != now[k]}
