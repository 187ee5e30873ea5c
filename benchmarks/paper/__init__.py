"""The paper's experiments as a resumable grid, and docs/RESULTS.md generated from its results.

    python -m benchmarks.paper --list                  # the cells and the estimated cost
    python -m benchmarks.paper [PART ...]              # table1 gk table2 control paper_budget
    python -m benchmarks.paper --report                # regenerate docs/RESULTS.md only
                                                       # (and the READMEs' generated blocks)

Each cell trains its seeds (5; `python -m jaxswarm.run --seeds`) with its preset (the strong one,
the paper's for the paper-budget cells), evaluates every seed on the same 100 test layouts and
the 1000-layout set, and writes benchmarks/results/paper/<cell>.json
(config, seeds, per-seed success, interval, training time, versions) atomically: a cell whose JSON
exists is skipped; a cell interrupted half-way resumes from its run folder's last checkpoint.

The modules, each importing only those above it:
    cells     the paper's numbers, the grid's parts and cells      (add a cell here)
    records   where a cell's JSON lives, done or not, reading them back
    running   the command that trains a cell, resuming it, the record it writes
    claims    how two cells stand by their intervals; the claims section
    figures   the plots                                           (add a figure here)
    analyses  what the trained checkpoints show (probe, roles, transfer, failures)
    report    docs/RESULTS.md and the READMEs' generated blocks
    __main__  this command line
"""
