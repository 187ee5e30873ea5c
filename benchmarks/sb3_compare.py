"""stable-baselines3 (PyTorch, CPU) on the same environment, for the training-throughput comparison.

    python -m benchmarks.sb3_compare [--algos td3 dqn] [--ticks 300] [--out FILE]

A-CTDE in stable-baselines3's terms: every robot of every environment is one sub-environment of a
VecEnv, so one replay buffer and one policy serve all robots. The environment itself is jaxswarm's
(jit-compiled, stepped as one batch); the learner is SB3's, with the paper's sizes: 400-300 (TD3) or
64-128 (DQN) networks, batch 100, one gradient step per tick. Needs the `[compare]` extra.
"""

import argparse
import time

import jax
import numpy as np

from benchmarks.common import emit, environment_record
from jaxswarm.envs import NUM_ACTIONS, OBS_DIM, CollectiveTransport, discrete_to_wheel_delta


def make_vec_env(num_envs, num_robots=4, obstacles="2", discrete=False, seed=0):
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecEnv

    env = CollectiveTransport(num_robots, obstacles)
    params = env.default_params
    step = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None)))
    reset = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))
    bound = params.max_wheel_delta

    class RobotsAsEnvs(VecEnv):
        """num_envs * num_robots sub-environments, one per robot."""

        def __init__(self):
            obs_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
            if discrete:
                act_space = gym.spaces.Discrete(NUM_ACTIONS)
            else:
                act_space = gym.spaces.Box(-bound, bound, (2,), np.float32)
            super().__init__(num_envs * num_robots, obs_space, act_space)
            self._key = jax.random.key(seed)
            self._state = None
            self._actions = None

        def _keys(self):
            self._key, sub = jax.random.split(self._key)
            return jax.random.split(sub, num_envs)

        def reset(self):
            obs, self._state = reset(self._keys(), params)
            return np.asarray(obs).reshape(-1, OBS_DIM)

        def step_async(self, actions):
            self._actions = actions

        def step_wait(self):
            actions = np.asarray(self._actions)
            if discrete:
                delta = discrete_to_wheel_delta(actions.reshape(num_envs, num_robots), bound)
            else:
                delta = actions.reshape(num_envs, num_robots, 2)
            obs, self._state, reward, terminated, truncated, info = step(
                self._keys(), self._state, delta, params
            )
            obs = np.asarray(obs).reshape(-1, OBS_DIM)
            final = np.asarray(info.final_obs).reshape(-1, OBS_DIM)
            terminated = np.repeat(np.asarray(terminated), num_robots)
            truncated = np.repeat(np.asarray(truncated), num_robots)
            dones = terminated | truncated
            infos = [
                {"terminal_observation": final[i], "TimeLimit.truncated": bool(truncated[i])}
                if dones[i]
                else {}
                for i in range(len(dones))
            ]
            return obs, np.asarray(reward).reshape(-1), dones, infos

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            return [None] * self.num_envs

        def set_attr(self, attr_name, value, indices=None):
            pass

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * self.num_envs

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * self.num_envs

        def seed(self, seed=None):
            return [seed] * self.num_envs

    return RobotsAsEnvs()


def make_timed_learner(algo, num_envs):
    """Builds SB3's learner on the VecEnv and warms it past learning_starts.

    Returns timed(num_ticks) -> ticks per second of one `learn` call of num_ticks ticks.
    """
    import torch
    from stable_baselines3 import DQN, TD3

    torch.set_num_threads(2)
    venv = make_vec_env(num_envs, discrete=algo == "dqn")
    common = dict(batch_size=100, learning_starts=100, train_freq=1, gradient_steps=1, verbose=0)
    if algo == "td3":
        model = TD3("MlpPolicy", venv, policy_kwargs=dict(net_arch=[400, 300]), **common)
    else:
        model = DQN("MlpPolicy", venv, policy_kwargs=dict(net_arch=[64, 128]), **common)
    robots = venv.num_envs
    # SB3 counts timesteps over all sub-environments: one tick is `robots` timesteps.
    model.learn(total_timesteps=(100 + 50) * robots)  # past learning_starts, warm

    def timed(num_ticks):
        start = time.perf_counter()
        model.learn(total_timesteps=num_ticks * robots, reset_num_timesteps=False)
        return num_ticks / (time.perf_counter() - start)

    return timed


def measure(algo, num_ticks, num_envs):
    import torch

    ticks_per_s = make_timed_learner(algo, num_envs)(num_ticks)
    robots = num_envs * 4
    return {
        "benchmark": "sb3_train_throughput",
        "algo": algo,
        "method": "ic",
        "seeds": 1,
        "num_envs": num_envs,
        "num_robots": 4,
        "ticks_per_s": ticks_per_s,
        "robot_transitions_per_s": ticks_per_s * robots,
        "updates_per_s": ticks_per_s,  # one gradient step per tick
        "torch": torch.__version__,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", default=["td3", "dqn"])
    parser.add_argument("--ticks", type=int, default=300)
    parser.add_argument("--envs", type=int, default=1)
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    base = environment_record()
    for algo in args.algos:
        emit({**measure(algo, args.ticks, args.envs), **base}, args.out)


if __name__ == "__main__":
    main()
