"""The strong preset on Table I's obstacle sets: 5-seed cells beside scripted and the paper.

    python -m benchmarks.strong --list        # the cells still to run, in the order they run
    python -m benchmarks.strong [PATTERN ...] # run cells ("table1-dqn-*"; default: all)
    python -m benchmarks.strong --report      # only rewrite the READMEs' generated blocks

These are the paper grid's Table I cells (benchmarks.paper.cells): the strong preset, 5 seeds,
each algorithm's grid ticks, evaluated on the paper's 100 test layouts and the 1000-layout test
set, written to benchmarks/results/paper/<cell>.json. This command runs them in the order that
answers issue 12 first (the best algorithm on every obstacle set, then the others) and is
otherwise `python -m benchmarks.paper table1`: a cell whose JSON exists is skipped; one
interrupted half-way resumes from its run folder. Nothing here chooses anything on the test
layouts: the preset was chosen on the validation layouts (benchmarks/README.md, lever table).
"""

import argparse
import fnmatch

from benchmarks.paper.cells import OBSTACLE_SETS, cell
from benchmarks.paper.records import ROOT, fmt, is_done
from benchmarks.paper.report import write_report
from benchmarks.paper.running import StaleRunFolder, run_cell

# The best algorithm first, on every obstacle set (GSP on 2 cylinders first: seeds 0-4 of the
# default run); then the others, 2 cylinders first.
ORDER = (
    [("dqn", m, o) for o in OBSTACLE_SETS for m in ("gsp", "ic")]
    + [(a, m, "2") for a in ("ddqn", "ddpg", "td3") for m in ("ic", "gsp")]
    + [(a, m, o) for a in ("ddqn", "ddpg", "td3") for o in ("4", "gate") for m in ("ic", "gsp")]
)


def cells():
    return [cell("table1", a, m, o) for a, m, o in ORDER]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("patterns", nargs="*", help="cell-name patterns (default: every cell)")
    parser.add_argument("--list", action="store_true", help="list the cells still to run")
    parser.add_argument("--report", action="store_true", help="only rewrite the READMEs")
    parser.add_argument("--root", default=ROOT)
    args = parser.parse_args(argv)
    if not args.report:
        chosen = cells()
        if args.patterns:
            chosen = [
                c for c in chosen if any(fnmatch.fnmatchcase(c["name"], p) for p in args.patterns)
            ]
            if not chosen:
                parser.error(f"{args.patterns} name no cell; --list shows them")
        todo = [c for c in chosen if not is_done(c, args.root)]
        print(f"{len(todo)} cells to run", flush=True)
        for c in todo:
            print(f"  {c['name']}: {c['ticks']} ticks x {c['seeds']} seeds", flush=True)
        if args.list:
            return 0
        for c in todo:
            try:
                record = run_cell(c, args.root)
            except StaleRunFolder as error:
                parser.error(str(error))
            print(
                f"{c['name']}: {fmt(record)} on 100 test layouts, "
                f"{fmt(record, '_1000')} on 1000; training {record['train_wall_s'] / 60:.1f} min",
                flush=True,
            )
            write_report(args.root)
    write_report(args.root)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
