"""The two DDPG forms of the GSP network, trained side by side with the CLI's default run.

    python -m benchmarks.gsp_forms          # trains what is missing (about 3 min a form), then
                                            # writes benchmarks/results/gsp_forms/summary.json

"bandit" is `gsp.mode=ddpg` (the default: a one-step bandit, no discount, no target networks);
"ddpg_paper" is the paper's Algorithm 2 (discount 0.99, target networks, OU noise when acting,
critic weight decay). Both train DQN-GSP on 2 cylinders with the fast preset, 3 seeds. Each
seed's final GSP network is scored on held-out samples: the last 20 000 (broadcasts, label)
pairs that the *other* form's seeds stored, against predicting 0 (the labels' mean square).
"""

import json
import os

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.common import environment_record
from jaxswarm.files import write_json_atomically

ROOT = os.path.join("benchmarks", "results", "gsp_forms")
FORMS = {"bandit": [], "ddpg_paper": ["--set", "gsp.mode=ddpg_paper"]}
SEEDS = 3
HELD_OUT = 20_000


def train_missing():
    from jaxswarm.run import main

    for form, extra in FORMS.items():
        out = os.path.join(ROOT, form)
        if os.path.isfile(os.path.join(out, "eval.json")):
            continue
        argv = ["--seeds", str(SEEDS), "--no-progress", "--out", out, *extra]
        if os.path.isdir(os.path.join(out, "checkpoints")):
            argv = ["--out", out, "--resume", "--no-progress"]
        if main(argv) != 0:
            raise SystemExit(f"training {form} failed")


def held_out_samples(carry):
    """The last HELD_OUT GSP samples of every seed of a run: (inputs (S*H, N), labels (S*H,))."""
    buffer = carry.gsp.buffer
    size = int(np.min(np.asarray(buffer.size)))
    inputs = np.asarray(buffer.data.inputs[:, size - HELD_OUT : size])
    labels = np.asarray(buffer.data.label[:, size - HELD_OUT : size])
    return inputs.reshape(-1, inputs.shape[-1]), labels.reshape(-1)


def main():
    from jaxswarm.analysis import load_run
    from jaxswarm.learners import make_gsp

    train_missing()
    runs = {form: load_run(os.path.join(ROOT, form)) for form in FORMS}
    samples = {form: held_out_samples(carry) for form, (_, carry, _) in runs.items()}
    summary = {"environment": environment_record(), "held_out_per_seed": HELD_OUT, "forms": {}}
    for form, (trainer, carry, seeds) in runs.items():
        other = next(f for f in FORMS if f != form)
        inputs, labels = samples[other]
        gsp = make_gsp(trainer.config.gsp, trainer.config.num_robots)
        predict = jax.jit(gsp.predict)
        mse = [
            float(jnp.mean(jnp.square(predict(jax.tree.map(lambda x, i=i: x[i], carry.gsp), inputs)
                                      - labels)))
            for i in range(len(seeds))
        ]  # fmt: skip
        with open(os.path.join(ROOT, form, "eval.json")) as f:
            result = json.load(f)
        summary["forms"][form] = {
            "gsp_mode": trainer.config.gsp.mode,
            "discount": trainer.config.gsp.effective_discount,
            "success_per_seed": result["per_seed"],
            "success_rate": result["success_rate"],
            "ci95": result["ci95"],
            "train_wall_s": result["train_wall_s"],
            "held_out_from": other,
            "prediction_mse_per_seed": mse,
            "predict_zero_mse": float(np.mean(np.square(labels))),
            # the labels' typical size, back in radians per tick
            "label_rms_rad_per_tick": float(
                np.sqrt(np.mean(np.square(labels))) / trainer.config.gsp_label_scale
            ),
            "gsp_label_scale": trainer.config.gsp_label_scale,
        }
    write_json_atomically(os.path.join(ROOT, "summary.json"), summary)
    print(json.dumps(summary["forms"], indent=2))


if __name__ == "__main__":
    main()
