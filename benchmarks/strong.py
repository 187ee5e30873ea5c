"""The strong preset on Table I's obstacle sets: 5-seed cells beside scripted and the paper.

    python -m benchmarks.strong --list        # the cells, in the order they run
    python -m benchmarks.strong [PATTERN ...] # run cells ("strong-dqn-*"; default: all)
    python -m benchmarks.strong --report      # only rewrite the READMEs' generated blocks

Each cell is `python -m jaxswarm.run --preset strong` with 5 seeds, on the strong preset's own
budget, evaluated on the paper's 100 test layouts and the 1000-layout test set, and written to
benchmarks/results/strong/<cell>.json in the paper grid's schema (benchmarks.paper.running):
a cell whose JSON exists is skipped; one interrupted half-way resumes from its run folder.
Nothing here chooses anything on the test layouts: the preset was chosen on the validation
layouts (benchmarks/README.md, the lever table).
"""

import argparse
import fnmatch
import os

from benchmarks.paper.cells import OBSTACLE_SETS, cell
from benchmarks.paper.records import fmt, is_done
from benchmarks.paper.running import run_cell

ROOT = os.path.join("benchmarks", "results", "strong")
SEEDS = 5
# The best algorithm first, on every obstacle set (GSP on 2 cylinders first: seeds 0-4 of the
# default run); then the others, 2 cylinders first.
ORDER = (
    [("dqn", m, o) for o in OBSTACLE_SETS for m in ("gsp", "ic")]
    + [(a, m, "2") for a in ("ddqn", "ddpg", "td3") for m in ("ic", "gsp")]
    + [(a, m, o) for a in ("ddqn", "ddpg", "td3") for o in ("4", "gate") for m in ("ic", "gsp")]
)


def cells():
    return [cell("strong", a, m, o, preset="strong") for a, m, o in ORDER]


# Training ticks per algorithm: the preset's own budget, and less where a 5-seed cell of it would
# not train within 20 minutes on the 2-core machine (a DDPG/TD3 update costs about 13 DQN ones).
ACTOR_CRITIC_TICKS = 40_000


def ticks(c):
    from jaxswarm.config import strong_config

    budget = strong_config().total_ticks
    return min(budget, ACTOR_CRITIC_TICKS) if c["algo"] in ("ddpg", "td3") else budget


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("patterns", nargs="*", help="cell-name patterns (default: every cell)")
    parser.add_argument("--seeds", type=int, default=SEEDS)
    parser.add_argument("--list", action="store_true", help="list the cells still to run")
    parser.add_argument("--report", action="store_true", help="only rewrite the README blocks")
    parser.add_argument("--root", default=ROOT)
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds {args.seeds} is out of range; allowed >= 1")
    os.makedirs(args.root, exist_ok=True)
    if not args.report:
        chosen = cells()
        if args.patterns:
            chosen = [
                c
                for c in chosen
                if any(fnmatch.fnmatchcase(c["name"], p) for p in args.patterns)
            ]
            if not chosen:
                parser.error(f"{args.patterns} name no cell; --list shows them")
        todo = [c for c in chosen if not is_done(c, args.root)]
        print(f"{len(todo)} cells to run, {args.seeds} seeds each", flush=True)
        for c in todo:
            print(f"  {c['name']}: {ticks(c)} ticks", flush=True)
        if args.list:
            return 0
        for c in todo:
            record = run_cell(c, ticks(c), args.seeds, args.root)
            print(
                f"{c['name']}: {fmt(record)} on 100 test layouts, "
                f"{100 * record.get('success_rate_1000', float('nan')):.1f}% on 1000; "
                f"training {record['train_wall_s'] / 60:.1f} min",
                flush=True,
            )
            write_readmes(args.root)
    write_readmes(args.root)
    return 0


def write_readmes(root):
    if root == ROOT:  # the READMEs quote this benchmark's own files, never a scratch root's
        from benchmarks import readme_figures

        readme_figures.write_readmes()


if __name__ == "__main__":
    raise SystemExit(main())
