"""jaxswarm.learners: networks, replay, DQN/DDQN, DDPG/TD3, GSP predictor, losses.

Nothing here imports environment code; the training loop in ``jaxswarm`` wires the two together.
"""

from .base import Learner, LearnerState, Metrics
from .ddpg import DDPGConfig, make_ddpg, td3_config
from .dqn import DQNConfig, make_dqn
from .exploration import (
    epsilon_greedy,
    gaussian_noise,
    held_epsilon_greedy,
    hold_reset,
    linear_epsilon,
    ou_init,
    ou_reset,
    ou_step,
)
from .gsp import GSP, GSPConfig, GSPSample, GSPState, gsp_reward, make_gsp
from .losses import double_q_learning_td_error, q_learning_td_error, td_error, td_loss
from .networks import MLP, Actor, Critic, QNetwork
from .nstep import NStepWindow, nstep_transition, window_init, window_push
from .replay import (
    ReplayState,
    Transition,
    make_transition,
    replay_add,
    replay_init,
    replay_sample,
    replay_take,
    written_slots,
)

__all__ = [
    "GSP",
    "MLP",
    "NStepWindow",
    "Actor",
    "Critic",
    "DDPGConfig",
    "DQNConfig",
    "GSPConfig",
    "GSPSample",
    "GSPState",
    "Learner",
    "LearnerState",
    "Metrics",
    "QNetwork",
    "ReplayState",
    "Transition",
    "double_q_learning_td_error",
    "epsilon_greedy",
    "gaussian_noise",
    "gsp_reward",
    "held_epsilon_greedy",
    "hold_reset",
    "linear_epsilon",
    "make_ddpg",
    "make_dqn",
    "make_gsp",
    "make_transition",
    "nstep_transition",
    "ou_init",
    "ou_reset",
    "ou_step",
    "q_learning_td_error",
    "replay_add",
    "replay_init",
    "replay_sample",
    "replay_take",
    "td3_config",
    "td_error",
    "td_loss",
    "window_init",
    "window_push",
    "written_slots",
]
