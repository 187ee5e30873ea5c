"""Running a cell: the `jaxswarm.run` command that trains it, resuming it where it stopped, and
the record it leaves (benchmarks/results/paper/<cell>.json, written atomically)."""

import json
import os
import time

from benchmarks.common import environment_record
from benchmarks.paper.cells import (
    EVAL_EVERY_CHUNKS,
    SELECT_EVERY_CHUNKS,
    cell_seeds,
    cell_ticks,
    gate_every,
    scoring_every,
    select_from,
)
from benchmarks.paper.records import (
    ROOT,
    cell_path,
    changed_fields,
    gsp_changes,
    learner_changes,
)
from jaxswarm.config import TrainConfig, strong_config
from jaxswarm.files import write_json_atomically


def training_wall_s(rows, last_session_s):
    """Wall time of a run over all its sessions: `wall_s` in metrics.jsonl restarts at 0 when a
    run resumes, so each session's last value is summed; the last session counts in full
    (`last_session_s`, eval.json's figure, includes the final evaluation)."""
    finished, previous = 0.0, 0.0
    for row in rows:
        if row["wall_s"] < previous:  # a resumed session began
            finished += previous
        previous = row["wall_s"]
    # A row of the last session was written within it; a later last row belongs to an earlier
    # session, and the last one added none (it resumed after training had ended: only the
    # final evaluation was left).
    if previous > last_session_s:
        finished += previous
    return finished + last_session_s


def cell_argv(c, ticks, seeds, out, trained=None):
    """The `jaxswarm.run` arguments that train cell c from scratch. `trained`, a record's
    TrainConfig fields, gives the scorings' pace it ran with where the plan's has changed since."""

    def pace(field, planned):
        # a record without the field trained with its default (it did not exist yet)
        return planned if trained is None else trained.get(field, getattr(TrainConfig, field))

    eval_every = pace("eval_every", scoring_every(EVAL_EVERY_CHUNKS, c["algo"], ticks))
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
        # Test success every few chunks, for the time-to-learn curves.
        "--set",
        f"eval_every={eval_every}",
    ]
    if c["failures"]:
        argv.append("--failures")
    if c.get("preset"):  # every cell names its preset; the CLI default may change
        argv += ["--preset", c["preset"]]
    if c.get("preset") == "strong":  # only what differs from the preset goes on the command
        strong = strong_config()
        select_every = pace(
            "select_every", scoring_every(SELECT_EVERY_CHUNKS[c["algo"]], c["algo"], ticks)
        )
        if select_every != strong.select_every:
            argv += ["--set", f"select_every={select_every}"]
        first = pace("select_from", select_from(c, ticks) if isinstance(ticks, int) else 0)
        if first != strong.select_from:
            argv += ["--set", f"select_from={first}"]
        every = pace("gate_every", gate_every(ticks, strong.gate_every))
        if c["obstacles"] == "gate" and every != strong.gate_every:
            argv += ["--set", f"gate_every={every}"]
    for key, value in c["extra"].items():
        argv += ["--set", f"{key}={value}"]
    return argv


CHOSEN_FIELDS = (
    "policy",
    "chosen_tick",
    "selection_score",
    "per_seed_last_iterate",
)


# A 5-seed cell's checkpoint took about 6 s to write, after every 40-50 s chunk: 200 s of a 35
# min DQN cell. Every 2 minutes, a crash costs at most that much training.
CHECKPOINT_EVERY_S = 120


class StaleRunFolder(RuntimeError):
    """A cell's run folder holds a run that trained otherwise than the cell's command does
    today: its preset (or the plan's pace) has changed since, and the record was moved away."""


def folder_changes(out, argv):
    """{field: (the run's in `out`, what `argv` trains today)} over the run's whole config
    (dotted names, as `--set` takes them) and its seeds. A field the run's config.json lacks
    counts as its default, as `--resume` reads it (checkpoint.config_from_dict)."""
    from jaxswarm import checkpoint, run

    path = os.path.join(out, "config.json")
    try:
        with open(path) as f:
            saved = json.load(f)
        was = checkpoint.config_from_dict(TrainConfig, saved["config"]).to_dict()
        was.update(seeds=saved["seeds"], first_seed=saved["first_seed"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise StaleRunFolder(
            f"{path} cannot be read ({error!r}), so the run in {out} cannot be resumed as the "
            "cell; move the folder aside (or delete it) to train the cell afresh"
        ) from None
    args = run.build_parser().parse_args(argv)
    now = dict(run.make_config(args).to_dict(), seeds=args.seeds, first_seed=args.seed)
    was, now = json.loads(json.dumps([_flat(was), _flat(now)]))  # tuples as lists, both sides
    return {
        k: (was.get(k), now.get(k)) for k in sorted(set(was) | set(now)) if was.get(k) != now.get(k)
    }


def _flat(tree, prefix=""):
    flat = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(_flat(value, f"{prefix}{key}."))
        else:
            flat[prefix + key] = value
    return flat


def _changes_text(changed):
    return ", ".join(f"{k} {was} there, {now} today" for k, (was, now) in changed.items())


def run_cell(c, root=ROOT, runner=None, ticks=None, seeds=None):
    """Trains and evaluates one cell, then writes its JSON. `runner` is jaxswarm.run.main;
    `ticks` and `seeds` override the cell's own (a scratch grid's, or a test's)."""
    if runner is None:
        from jaxswarm.run import main as runner
    out = os.path.join(root, c["name"])
    argv = cell_argv(c, cell_ticks(c, ticks), cell_seeds(c, seeds), out)
    if os.path.isfile(os.path.join(out, "config.json")) and os.path.isdir(
        os.path.join(out, "checkpoints")
    ):
        changed = folder_changes(out, argv)
        if changed:
            raise StaleRunFolder(
                f"cell {c['name']}: {out} holds a run of other settings than the cell trains "
                f"today ({_changes_text(changed)}); resuming it would record that run under "
                "today's name. Move the folder aside (or delete it) to train the cell afresh"
            )
        argv = ["--out", out, "--resume", "--no-progress"]
    # Not part of the cell's command: when checkpoints are written changes no result.
    argv += ["--checkpoint-every", str(CHECKPOINT_EVERY_S)]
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
        # a cell that chose its policies on the selection layouts (select_every): which, and
        # what the last iterates scored instead
        **{k: report[k] for k in CHOSEN_FIELDS if k in report},
        "train_wall_s": wall_s,
        # whether the run's programs were compiled or loaded (jaxswarm.compile_cache)
        "compile_cache": report.get("compile_cache"),
        "curve": curve,
        # The gate's curriculum opening when training stopped (tests use env.gate_opening).
        "final_gate_opening": rows[-1].get("gate_opening") if c["obstacles"] == "gate" else None,
        # The from-scratch command, also for a cell that was resumed to finish.
        "command": "python -m jaxswarm.run "
        + " ".join(cell_argv(c, config["config"]["total_ticks"], config["seeds"], out)),
        "config": config,
        **environment_record(),
    }
    write_json_atomically(cell_path(c, root), record)
    return record


# ------------------------------------------------------------------------------------------
# the results document


def from_scratch_command(record):
    """The from-scratch command of a cell record (older records may hold a --resume one)."""
    # Where the preset has changed the learner since, today's preset alone would not train
    # what the record holds: the command sets those fields back, as a cell's extra fields.
    undone = {
        f"{record['algo']}.{field}": _set_text(was)
        for field, (was, _) in learner_changes(record).items()
    }
    undone.update({f"gsp.{k}": _set_text(was) for k, (was, _) in gsp_changes(record).items()})
    c = _cell_of(record, {**record["extra"], **undone})
    config = record["config"]
    ticks = config["config"].get("total_ticks", "?")
    out = os.path.join(ROOT, record["name"])
    argv = cell_argv(c, ticks, config["seeds"], out, trained=config["config"])
    # The environment's settings, likewise, as the command without them would train them today.
    changed = _env_changes(record, argv)
    if changed:
        c["extra"].update({f"env.{k}": _set_text(was) for k, (was, _) in changed.items()})
        argv = cell_argv(c, ticks, config["seeds"], out, trained=config["config"])
    return "python -m jaxswarm.run " + " ".join(argv)


def env_changes(record):
    """{env field: (the cell's value, the value its command would train with today)} where its
    preset has changed the environment since the cell trained (the route of the progress, the
    readings the policy sees, ...). A field the record lacks counts as its default, as in
    `learner_changes`. A record that names too little to make its command has none."""
    fields = ("name", "part", "algo", "method", "obstacles", "robots", "failures", "extra")
    if not all(k in record for k in fields) or "seeds" not in record.get("config", {}):
        return {}
    config = record["config"]
    argv = cell_argv(
        _cell_of(record, record["extra"]), config["config"].get("total_ticks", 1),
        config["seeds"], "out",
    )  # fmt: skip
    return _env_changes(record, argv)


def _cell_of(record, extra):
    """The cell a record trained, as `cell_argv` reads it, with `extra` as its --set fields.
    Cells recorded before they named their preset were the fast preset's (then the default)."""
    c = {k: record[k] for k in ("name", "part", "algo", "method", "obstacles", "robots")}
    return dict(c, failures=record["failures"], extra=extra, preset=record.get("preset", "fast"))


def _env_changes(record, argv):
    from jaxswarm import run

    trained = record.get("config", {}).get("config", {}).get("env")
    if not trained or record.get("preset") is None:
        return {}
    try:
        args = run.build_parser().parse_args([a for a in argv if a != "?"])
        now = run.make_config(args).env
    except run.UsageError:  # a record whose command no longer parses: nothing to compare
        return {}
    return changed_fields(trained, now)


def _set_text(value):
    """A record's JSON value as `--set` reads it back (jaxswarm.config._convert)."""
    if isinstance(value, str):
        return value
    return json.dumps(value).replace(" ", "")
