"""One centralised policy (CTCE, brax's PPO) against the paper's decentralised A-CTDE cells.

    python -m benchmarks.ctce --list          # the cells still to run
    python -m benchmarks.ctce [PATTERN ...]   # run them ("ctce-brax-ppo-4"; default: all)

Each cell trains `python -m jaxswarm.run --algo brax-ppo` (the strong preset's environment:
reward, wheel bound, episode length) with 3 seeds on one of Table I's obstacle sets, and writes
benchmarks/results/ctce/<cell>.json with the run's eval.json fields, the command, the training
wall time, brax's version and the machine. A cell whose JSON exists is skipped; brax's trainers
cannot resume, so an interrupted cell starts again. `python -m benchmarks.paper --report` puts the
table beside the grid's A-CTDE cells in benchmarks/README.md and docs/RESULTS.md.
"""

import argparse
import fnmatch
import json
import os
import shutil

from benchmarks.common import environment_record
from benchmarks.paper.beyond import CTCE_ROOT as ROOT
from benchmarks.paper.cells import OBSTACLE_SETS
from jaxswarm.files import write_json_atomically

SEEDS = 3
TICKS = 20_000  # of 256 environments: 5.1M environment steps, brax's usual budget
ENVS = 256


def cells():
    return [
        {"name": f"ctce-{algo}-{o}-n4", "algo": algo, "method": "ctce", "obstacles": o,
         "robots": 4, "seeds": SEEDS, "ticks": TICKS, "envs": ENVS}
        for algo in ("brax-ppo",) for o in OBSTACLE_SETS
    ]  # fmt: skip


def cell_argv(c, out):
    return [
        "--algo", c["algo"], "--obstacles", c["obstacles"], "--robots", str(c["robots"]),
        "--steps", str(c["ticks"]), "--envs", str(c["envs"]), "--seeds", str(c["seeds"]),
        "--out", out, "--no-progress",
    ]  # fmt: skip


def run_cell(c, root=ROOT, runner=None):
    """Trains and evaluates one CTCE cell from scratch, then writes its JSON record."""
    from jaxswarm.envs.brax_env import quietly

    with quietly():
        import brax
    if runner is None:
        from jaxswarm.run import main as runner
    out = os.path.join(root, c["name"])
    shutil.rmtree(out, ignore_errors=True)  # brax cannot resume: a half-run cell starts again
    argv = cell_argv(c, out)
    code = runner(argv)
    if code != 0:
        raise RuntimeError(f"cell {c['name']} failed (exit code {code}); its folder is {out}")
    with open(os.path.join(out, "eval.json")) as f:
        report = json.load(f)
    record = {
        **c,
        **report,  # its "ticks" are those brax ran: whole epochs, rounded up
        "command": "python -m jaxswarm.run " + " ".join(argv),
        "brax": brax.__version__,
        **environment_record(),
    }
    write_json_atomically(os.path.join(root, c["name"] + ".json"), record)
    return record


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("patterns", nargs="*", help="cell-name patterns (default: every cell)")
    parser.add_argument("--list", action="store_true", help="list the cells still to run")
    args = parser.parse_args(argv)
    chosen = [
        c
        for c in cells()
        if not args.patterns or any(fnmatch.fnmatchcase(c["name"], p) for p in args.patterns)
    ]
    if not chosen:
        parser.error(f"{args.patterns} name no cell; --list shows them")
    todo = [c for c in chosen if not os.path.isfile(os.path.join(ROOT, c["name"] + ".json"))]
    print(f"{len(todo)} CTCE cells to run", flush=True)
    for c in todo:
        print(f"  {c['name']}: {c['ticks']} ticks x {c['envs']} envs x {c['seeds']} seeds")
    if args.list:
        return 0
    for c in todo:
        record = run_cell(c)
        print(f"{c['name']}: {100 * record['success_rate']:.0f}%", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
