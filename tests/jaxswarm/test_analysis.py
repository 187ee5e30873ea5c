"""The probe of a GSP network and policies run with other swarm sizes."""

import jax
import numpy as np
import pytest

from jaxswarm import analysis
from jaxswarm.train import make_train
from tests.jaxswarm.test_train import tiny


@pytest.fixture(scope="module")
def gsp_run():
    trainer = make_train(tiny("td3", "gsp"))
    return trainer, jax.jit(trainer.init)(jax.random.key(0))


def test_probe_feeds_each_slot_alone_and_all_together(gsp_run):
    trainer, carry = gsp_run
    t, inputs, alone, together = analysis.gsp_probe(trainer, carry, num_points=50)
    assert inputs.shape == (4, 50) and alone.shape == (4, 50) and together.shape == (50,)
    # frequencies rise with the slot: slot k completes k + 1 periods over [0, 2 pi]
    spectrum = np.abs(np.fft.rfft(inputs[:, :-1] - inputs[:, :-1].mean(axis=1, keepdims=True)))
    assert list(np.argmax(spectrum, axis=1)) == [1, 2, 3, 4]
    # feeding one slot moves the prediction away from feeding none
    assert not np.allclose(alone[0], alone[0][0])


@pytest.mark.parametrize("num_robots", [3, 6])
def test_a_four_robot_policy_runs_with_other_swarm_sizes(gsp_run, num_robots):
    trainer, carry = gsp_run
    evaluate = jax.jit(lambda c, k: analysis.evaluate_with_robots(trainer, c, num_robots, k))
    result = evaluate(carry, jax.random.split(jax.random.key(2), 2))
    assert result.robot_path.shape[-2] == num_robots
    assert np.all(np.isfinite(np.asarray(result.payload_path)))


def test_gk_refuses_another_swarm_size():
    trainer = make_train(tiny("td3", "gk"))
    with pytest.raises(ValueError, match="GK"):
        analysis.evaluate_with_robots(trainer, None, 6)


def test_goal_facing_robot_counts_the_leader():
    class Result:
        pass

    result = Result()
    result.payload_path = np.zeros((1, 2, 2))
    # robot 2 sits on the goal side (+x) of the payload
    result.robot_path = np.array([[[[-0.6, 0], [0, 0.6], [0.6, 0], [0, -0.6]]] * 2])
    assert analysis.goal_facing_robot(result, tick=1)[0] == 2


def test_leader_share_counts_running_episodes_only():
    class Result:
        pass

    result = Result()
    result.payload_path = np.zeros((2, 4, 2))
    east = [[0.6, 0], [0, 0.6], [-0.6, 0], [0, -0.6]]  # robot 0 faces the goal (+x)
    north = [[0, 0.6], [0.6, 0], [0, -0.6], [-0.6, 0]]  # robot 1 does
    result.robot_path = np.array([[east] * 4, [north] * 4])
    result.length = np.array([4, 2])  # the second episode ends after 2 ticks
    ticks, share = analysis.leader_share(result, every=1)
    assert list(ticks) == [0, 1, 2, 3]
    np.testing.assert_allclose(share[:2], [[0.5, 0.5, 0, 0]] * 2)
    np.testing.assert_allclose(share[2:], [[1, 0, 0, 0]] * 2)


def test_failure_distances_measure_from_the_goal_circle():
    class Result:
        pass

    result = Result()
    result.success = np.array([True, False, False])
    result.length = np.array([2, 3, 3])
    result.payload_path = np.array([[[4.5, 0]] * 3, [[0, 0]] * 3, [[4.5, 3.0]] * 3])
    np.testing.assert_allclose(analysis.failure_distances(result), [2.5, 1.0])
