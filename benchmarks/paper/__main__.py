"""`python -m benchmarks.paper`: run the grid's cells, or only regenerate its report."""

import argparse
import os

from benchmarks.paper import __doc__ as PACKAGE_DOC
from benchmarks.paper.cells import (
    PARTS,
    cell_seeds,
    cell_ticks,
    estimate_seconds,
    grid,
    select,
)
from benchmarks.paper.records import ROOT, fmt, is_done, load_results, pace
from benchmarks.paper.report import write_report
from benchmarks.paper.running import StaleRunFolder, run_cell


def main(argv=None):
    parser = argparse.ArgumentParser(description=PACKAGE_DOC.splitlines()[0])
    parser.add_argument(
        "parts",
        nargs="*",
        help="parts or cell-name patterns, run in order (default: every part)",
    )
    parser.add_argument(
        "--ticks",
        type=int,
        default=None,
        help="override every cell's training ticks (scratch grids)",
    )
    parser.add_argument(
        "--seeds", type=int, default=None, help="override every cell's seeds (scratch grids)"
    )
    parser.add_argument("--list", action="store_true", help="list cells and the estimate")
    parser.add_argument(
        "--report",
        action="store_true",
        help="only regenerate docs/RESULTS.md and the READMEs' generated blocks",
    )
    parser.add_argument(
        "--figures", action="store_true", help="also redo the figures and analyses (docs/figures)"
    )
    parser.add_argument("--root", default=ROOT)
    args = parser.parse_args(argv)
    for name in ("ticks", "seeds"):
        value = getattr(args, name)
        if value is not None and value < 1:
            parser.error(f"--{name} {value} is out of range; allowed >= 1")
    os.makedirs(args.root, exist_ok=True)
    # --report and --figures only read finished cells: they never start training.
    if args.parts and (args.report or args.figures):
        parser.error("--report and --figures take no parts: they never train")
    if not (args.report or args.figures):
        try:
            todo = [c for c in select(grid(), args.parts or PARTS) if not is_done(c, args.root)]
        except ValueError as error:
            parser.error(str(error))
        every = [c for c in grid() if c in select(grid(), args.parts or PARTS)]
        whole = sum(estimate_seconds(c, args.ticks, args.seeds) for c in every)
        total = sum(estimate_seconds(c, args.ticks, args.seeds) for c in todo)
        print(
            f"{len(todo)} of {len(every)} cells to run, estimated {total / 3600:.1f} h on the "
            f"2-core machine ({whole / 3600:.1f} h for all {len(every)})",
            flush=True,
        )
        counted, ratio = pace(load_results(args.root), every)
        if ratio is not None and args.ticks is None and args.seeds is None:
            left = f": at that pace {total * ratio / 3600:.1f} h for the {len(todo)} left"
            print(
                f"the {counted} cells run so far without a note of other work beside them took "
                f"{ratio:.1f}x their estimates" + (left if todo else ""),
                flush=True,
            )
        for c in todo:
            print(
                f"  {c['name']}: {c['preset']} preset, {cell_ticks(c, args.ticks)} ticks x "
                f"{cell_seeds(c, args.seeds)} seeds, "
                f"~{estimate_seconds(c, args.ticks, args.seeds) / 60:.0f} min",
                flush=True,
            )
        if not args.list:
            for c in todo:
                try:
                    record = run_cell(c, args.root, ticks=args.ticks, seeds=args.seeds)
                except StaleRunFolder as error:
                    parser.error(str(error))
                print(f"{c['name']}: {fmt(record)}", flush=True)
                write_report(args.root)
    if args.figures:
        from benchmarks.paper.analyses import make_figures

        if args.root == ROOT:
            make_figures(load_results(args.root), args.root)
        else:  # a scratch grid's figures and analyses stay inside it
            make_figures(
                load_results(args.root),
                args.root,
                os.path.join(args.root, "figures"),
                os.path.join(args.root, "paper_analysis.json"),
            )
    if args.report or args.figures or not args.list:
        write_report(args.root)


if __name__ == "__main__":
    main()
