"""Learning, not plumbing: the default preset, trained briefly, carries the payload past obstacles.

Slow (about a minute on two cores): run with `pytest -m slow`.
"""

import jax
import numpy as np
import pytest

from jaxswarm import evaluation
from jaxswarm.config import strong_config
from jaxswarm.run import build_parser
from jaxswarm.train import evaluate_carry, make_train

TICKS = 16_000  # a fifth of the preset's budget
LAYOUTS = 200  # validation layouts: the test layouts are for reported scores only
# The scripted turn-to-goal controller scores about 88% on 2 cylinders; an untrained policy 0%.
THRESHOLD = 0.80


@pytest.mark.slow
def test_the_default_preset_learns_two_cylinders_in_a_fifth_of_its_budget():
    defaults = build_parser().parse_args([])
    config = strong_config(
        algo=defaults.algo, method=defaults.method, obstacles=defaults.obstacles, total_ticks=TICKS
    )
    assert config.obstacles == "2"
    trainer = make_train(config)
    carry = jax.jit(trainer.train)(jax.random.key(0))
    keys = evaluation.layout_keys(evaluation.VALIDATION, LAYOUTS)
    success = np.asarray(jax.jit(lambda c: evaluate_carry(trainer, c, keys))(carry).success)
    assert success.mean() >= THRESHOLD, f"{success.mean():.0%} of {LAYOUTS} validation layouts"
