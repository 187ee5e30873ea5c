"""How much a run loses to the choice of its checkpoint, and whether averaging checkpoints helps.

    python -m benchmarks.snapshots --algo dqn --method ic --obstacles 4 --seeds 0 1 2 \\
        --out benchmarks/results/snapshots/dqn-ic-4.json

Each seed trains with the strong preset as `jaxswarm.run` trains it (one compiled chunk after
another; scoring leaves training alone). After every chunk its live greedy policy, a snapshot,
plays the selection layouts and the validation layouts. Per seed, on the validation layouts (the
test layouts play no part):

- `chosen`: the snapshot the preset keeps, the best on the selection layouts among those scored
  every `select_every` chunks (ties to the later), and `chosen_every_chunk`, the one it would keep
  scoring every chunk;
- `best_snapshot`: the best snapshot on the validation layouts themselves, the most any choice
  among the snapshots could give;
- `union_top5`: the share of layouts that one of the five best snapshots on the selection layouts
  solves (their failures overlap little when it is far above each one's score);
- `ensembles`: the greedy action of the mean Q values of the K best snapshots on the selection
  layouts, a snapshot ensemble (Huang et al. 2017), scoring every chunk or every `select_every`.

DQN and DDQN with IC or GK only: their policy is the argmax of one Q network of the policy input,
so an ensemble is the argmax of the mean. Seeds already in --out are skipped and each seed is
written when it finishes; a file of other settings (its `config`) is refused.
"""

import argparse
import dataclasses
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.common import environment_record
from jaxswarm import evaluation, methods
from jaxswarm.config import strong_config
from jaxswarm.envs.transport import discrete_to_wheel_delta
from jaxswarm.files import write_json_atomically
from jaxswarm.learners.dqn import q_values
from jaxswarm.run import UsageError, _config_fields, _selection_due
from jaxswarm.train import make_train

ENSEMBLE_SIZES = (2, 3, 5)


def ensemble_policy(config, stacked_params, max_wheel_delta):
    """evaluation.Policy: the argmax of the mean of the Q networks whose params are stacked on a
    leading axis (one member: that network's own greedy policy)."""
    network_q = q_values(config.learner)

    def act(obs, team):
        x = methods.policy_input(config.method, obs, team)
        q = jax.vmap(lambda p: network_q(p, x))(stacked_params)
        # (snapshots, [ensemble members,] N, A): every network's vote counts alike
        q = q.reshape(-1, *q.shape[-2:]).mean(axis=0)
        return discrete_to_wheel_delta(jnp.argmax(q, axis=-1), max_wheel_delta)

    return act


def ranked(config, selection, ticks):
    """Indices of the snapshots that `jaxswarm.run` scores under `config` (its `select_every`,
    `select_from` and `chunk_ticks`; the last always), best first on the selection layouts, ties
    to the later, as `Trainer.keep` breaks them."""
    last = len(ticks) - 1
    scored = [
        i
        for i, t in enumerate(ticks)
        if i == last or _selection_due(config, t // config.chunk_ticks, t)
    ]
    return sorted(scored, key=lambda i: (selection[i], ticks[i]), reverse=True)


def study_seed(trainer, seed: int) -> dict:
    config = trainer.config
    env, env_params = trainer.env, trainer.env.check_params(config.env)
    validation = evaluation.layout_keys(evaluation.VALIDATION)
    run_chunk = jax.jit(lambda c: trainer.run_chunk(c, config.chunk_ticks), donate_argnums=0)
    score = jax.jit(trainer.score)
    carry = jax.jit(trainer.init)(jax.random.key(seed))
    snapshots, selection, solved, ticks = [], [], [], []
    start = time.time()
    while int(carry.tick) < config.total_ticks:
        ticks_left = config.total_ticks - int(carry.tick)
        if ticks_left < config.chunk_ticks:  # a last, shorter chunk, as jaxswarm.run ends
            carry = jax.jit(lambda c, n=ticks_left: trainer.run_chunk(c, n))(carry)
        else:
            carry = run_chunk(carry)
        live = trainer.acting(carry.replace(chosen=None))  # the live policy, not the chosen one
        snapshots.append(jax.device_get(live.learner.params))
        selection.append(float(np.mean(score(live, trainer.selection_keys).success)))
        solved.append(np.asarray(score(live, validation).success))
        ticks.append(int(carry.tick))
        print(
            f"seed {seed} tick {ticks[-1]}: selection {selection[-1]:.3f}, validation "
            f"{solved[-1].mean():.3f} ({time.time() - start:.0f} s)",
            flush=True,
        )
    solved = np.stack(solved)  # (snapshots, layouts)
    delta = env_params.max_wheel_delta
    play = jax.jit(
        lambda stacked: (
            evaluation.outcomes(
                env, env_params, ensemble_policy(config, stacked, delta), validation
            ).success
        )
    )

    def ensemble(indices):
        stacked = jax.tree.map(lambda *x: jnp.stack(x), *[snapshots[i] for i in indices])
        return float(np.mean(play(stacked)))

    every_chunk_rule = dataclasses.replace(config, select_every=1, select_from=0)
    every_chunk = ranked(every_chunk_rule, selection, ticks)
    preset = ranked(config, selection, ticks)
    record = {
        "seed": seed,
        "ticks": ticks,
        "selection": selection,
        "validation": [float(v) for v in solved.mean(axis=1)],
        "chosen": {"tick": ticks[preset[0]], "validation": float(solved[preset[0]].mean())},
        "chosen_every_chunk": {
            "tick": ticks[every_chunk[0]],
            "validation": float(solved[every_chunk[0]].mean()),
        },
        "best_snapshot": float(solved.mean(axis=1).max()),
        "union_top5": float(solved[every_chunk[:5]].any(axis=0).mean()),
        # one member reproduces its snapshot's own score: the check that the ensemble's policy
        # is the run's
        "ensemble_of_chosen_alone": ensemble(preset[:1]),
        "ensembles": {
            f"top{k}_every_{every}": ensemble(order[:k])
            for every, order in (("chunk", every_chunk), (config.select_every, preset))
            for k in ENSEMBLE_SIZES
        },
        "wall_s": time.time() - start,
    }
    print(json.dumps({k: v for k, v in record.items() if k not in ("ticks", "selection")}))
    return record


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="dqn", help="dqn or ddqn")
    parser.add_argument("--method", default="ic", help="ic or gk")
    parser.add_argument("--obstacles", default="4", help="0, 2, 4 or gate")
    parser.add_argument("--robots", type=int, default=4)
    parser.add_argument("--steps", type=int, default=None, help="ticks (default: the preset's)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", required=True, help="JSON file, resumed seed by seed")
    parser.add_argument(
        "--set", action="append", default=[], metavar="FIELD=VALUE", help="as jaxswarm.run's"
    )
    parser.set_defaults(envs=None, failures=False)  # the --set parsing of jaxswarm.run reads them
    args = parser.parse_args(argv)
    if args.algo not in ("dqn", "ddqn") or args.method not in ("ic", "gk"):
        print(
            f"error: --algo {args.algo} --method {args.method}: snapshot ensembles average Q "
            "networks of the observation, so --algo must be dqn or ddqn and --method ic or gk",
            file=sys.stderr,
        )
        return 2
    fields = {"algo": args.algo, "method": args.method, "obstacles": args.obstacles}
    fields["num_robots"] = args.robots
    try:
        config = strong_config(**_config_fields(args, fields))
    except (UsageError, ValueError, TypeError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if config.select_every < 1:
        print(
            f"error: select_every={config.select_every}: the study compares the snapshots a run "
            "chooses among, so select_every must be at least 1",
            file=sys.stderr,
        )
        return 2
    settings = json.loads(json.dumps(config.to_dict()))  # as the file holds them: lists
    record = {"config": settings, "seeds": {}}
    if os.path.exists(args.out):
        with open(args.out) as f:
            record = json.load(f)
        if record.get("config") != settings:
            print(
                f"error: {args.out} holds a study of other settings; give another --out",
                file=sys.stderr,
            )
            return 2
    trainer = make_train(config)
    command = "python -m benchmarks.snapshots " + " ".join(argv or sys.argv[1:])
    for seed in args.seeds:
        if str(seed) in record["seeds"]:
            print(f"seed {seed} already in {args.out}; skipped", flush=True)
            continue
        record["seeds"][str(seed)] = study_seed(trainer, seed)
        record.update(command=command, **environment_record())
        os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
        write_json_atomically(args.out, record)
    return 0


if __name__ == "__main__":
    sys.exit(main())
