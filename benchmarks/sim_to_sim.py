"""Sim-to-sim: policies trained on the planar step, evaluated under MuJoCo MJX dynamics.

    python -m benchmarks.sim_to_sim --list    # the cells still to evaluate
    python -m benchmarks.sim_to_sim           # evaluate them (those whose run folder exists)

For each chosen grid cell (benchmarks/results/paper/<cell>/, trained with the planar step), every
seed's final policy plays the paper's 100 test layouts again with `physics="mjx"`
(`python -m jaxswarm.eval <run> --physics mjx`), and so does the scripted controller. Writes
benchmarks/results/sim_to_sim/<cell>.json beside the planar scores of the same seeds on the same
layouts. A cell whose JSON exists is skipped; one not trained yet, or without its run folder
(checkpoints are not committed), is reported and skipped.
"""

import argparse
import dataclasses
import json
import os

from benchmarks.common import environment_record
from benchmarks.paper.beyond import SIM_TO_SIM_ROOT as ROOT
from benchmarks.paper.records import ROOT as GRID_ROOT
from jaxswarm.files import write_json_atomically

# Per obstacle set, the grid cells whose policies were at hand: DQN's IC and GSP, the preset's
# best algorithm, on 4 cylinders and the gate; on 2 cylinders the two GSP cells of the
# continuous-action learners (the IC cells' checkpoints were not kept).
CELLS = (
    "table1-ddpg-gsp-2-n4",
    "table1-td3-gsp-2-n4",
    "table1-dqn-ic-4-n4",
    "table1-dqn-gsp-4-n4",
    "table1-dqn-ic-gate-n4",
    "table1-dqn-gsp-gate-n4",
)


def evaluate_cell(name, grid_root=GRID_ROOT, root=ROOT):
    """Plays the cell's policies under MJX and writes the comparison record."""
    from jaxswarm import eval as eval_cli
    from jaxswarm.envs.mjx_physics import MjxSettings

    folder = os.path.join(grid_root, name)
    with open(os.path.join(grid_root, name + ".json")) as f:
        planar = json.load(f)
    argv = [folder, "--physics", "mjx"]
    mjx_file = os.path.join(
        folder, f"eval-obstacles{planar['obstacles']}-robots{planar['robots']}-test100-mjx.json"
    )
    # An evaluation already written after the cell finished training is of its final policies.
    finished = os.path.getmtime(os.path.join(grid_root, name + ".json"))
    if not (os.path.isfile(mjx_file) and os.path.getmtime(mjx_file) > finished):
        if eval_cli.main(argv) != 0:
            raise RuntimeError(f"python -m jaxswarm.eval {' '.join(argv)} failed")
    with open(mjx_file) as f:
        mjx = json.load(f)
    record = {
        "cell": name,
        "algo": planar["algo"],
        "method": planar["method"],
        "obstacles": planar["obstacles"],
        "robots": planar["robots"],
        "episodes": mjx["episodes"],
        "planar_per_seed": planar["per_seed"],
        "planar_success_rate": planar["success_rate"],
        "planar_scripted_success_rate": planar["scripted_success_rate"],
        "mjx_per_seed": mjx["per_seed"],
        "mjx_success_rate": mjx["success_rate"],
        "mjx_ci95": mjx["ci95"],
        "mjx_scripted_success_rate": mjx["scripted_success_rate"],
        "mjx_settings": dataclasses.asdict(MjxSettings()),
        "command": "python -m jaxswarm.eval " + " ".join(argv),
        "trained_by": planar["command"],
        **environment_record(),
    }
    os.makedirs(root, exist_ok=True)
    write_json_atomically(os.path.join(root, name + ".json"), record)
    return record


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--list", action="store_true", help="list the cells still to evaluate")
    args = parser.parse_args(argv)
    todo = [n for n in CELLS if not os.path.isfile(os.path.join(ROOT, n + ".json"))]
    # A cell is ready when its training finished (its JSON) and its policies are here.
    ready = [
        n
        for n in todo
        if os.path.isfile(os.path.join(GRID_ROOT, n + ".json"))
        and os.path.isdir(os.path.join(GRID_ROOT, n, "checkpoints"))
    ]
    for name in todo:
        print(f"  {name}" + ("" if name in ready else ": not trained here (yet), skipped"))
    if args.list:
        return 0
    for name in ready:
        record = evaluate_cell(name)
        print(
            f"{name}: planar {100 * record['planar_success_rate']:.0f}%, "
            f"MJX {100 * record['mjx_success_rate']:.0f}%",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
