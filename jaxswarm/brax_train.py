"""brax's PPO and SAC on the centralised view of the task (CTCE), from the CLI.

    python -m jaxswarm.run --algo brax-ppo --obstacles 4 --seeds 3
    python -m jaxswarm.run --algo brax-sac --set sac.learning_rate=1e-3

One policy sees all N robots' observations and drives all 2N wheels (`jaxswarm.envs.brax_env`),
where the paper's A-CTDE policies each see one robot. brax's trainers run unchanged; we hand them
the environment, the wrapper that draws a new layout at every reset, and a `progress_fn`. The
trained policy is then scored like every other run: greedy, on the fixed test layouts.

`total_ticks` counts ticks of the batch, as in `TrainConfig`: brax's `num_timesteps` is
`total_ticks * num_envs` environment steps (brax rounds it up to whole training epochs).
"""

import dataclasses
import functools
import time

import jax
import jax.numpy as jnp

from jaxswarm import evaluation
from jaxswarm.config import override, strong_config
from jaxswarm.envs import EnvParams
from jaxswarm.envs.brax_env import BraxTransport, quietly, wrap_for_training
from jaxswarm.envs.transport import OBSTACLES

BRAX_ALGOS = ("brax-ppo", "brax-sac")


@dataclasses.dataclass(frozen=True)
class PPOSettings:
    """Arguments of `brax.training.agents.ppo.train` (the names are brax's)."""

    learning_rate: float = 3e-4
    entropy_cost: float = 1e-3
    discounting: float = 0.99
    gae_lambda: float = 0.95
    unroll_length: int = 20
    batch_size: int = 64  # unrolls per minibatch
    num_minibatches: int = 8
    num_updates_per_batch: int = 4
    clipping_epsilon: float = 0.2
    reward_scaling: float = 0.1
    max_grad_norm: float = 0.5
    normalize_observations: bool = True
    hidden: tuple[int, ...] = (128, 128)  # the policy's and the value function's layers


@dataclasses.dataclass(frozen=True)
class SACSettings:
    """Arguments of `brax.training.agents.sac.train` (the names are brax's)."""

    learning_rate: float = 3e-4
    discounting: float = 0.99
    batch_size: int = 256
    grad_updates_per_step: int = 2  # per tick of the batch
    tau: float = 5e-3
    # 1, not PPO's 0.1: with rewards ten times smaller the entropy bonus outweighed them and SAC
    # stayed near random (0% after 20k ticks; 16% with these two settings in 15k ticks,
    # benchmarks/README.md, "brax's SAC").
    reward_scaling: float = 1.0
    min_replay_size: int = 8192  # environment steps; capped at half the run's budget
    max_replay_size: int = 300_000
    normalize_observations: bool = True
    hidden: tuple[int, ...] = (256, 256)


@dataclasses.dataclass(frozen=True)
class BraxConfig:
    """One brax run. `env` is the strong preset's environment unless the CLI's preset says
    otherwise, so CTCE and the A-CTDE cells face the same reward and wheel bound."""

    algo: str = "brax-ppo"
    obstacles: str = "2"
    num_robots: int = 4
    num_envs: int = 256
    total_ticks: int = 20_000
    num_evals: int = 10  # brax's own evaluations, which drive the progress bar
    num_eval_envs: int = 32
    env: EnvParams = dataclasses.field(default_factory=lambda: strong_config().env)
    ppo: PPOSettings = dataclasses.field(default_factory=PPOSettings)
    sac: SACSettings = dataclasses.field(default_factory=SACSettings)

    def __post_init__(self):
        if self.algo not in BRAX_ALGOS:
            raise ValueError(f"algo={self.algo!r} is not allowed; choose one of {BRAX_ALGOS}")
        if self.obstacles not in OBSTACLES:
            raise ValueError(f"obstacles={self.obstacles!r} is not allowed; choose one of "
                             f"{OBSTACLES}")  # fmt: skip
        for name, low in (("num_robots", 1), ("num_envs", 1), ("total_ticks", 0),
                          ("num_evals", 1), ("num_eval_envs", 1)):  # fmt: skip
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ValueError(f"{name}={value!r} is out of range; allowed integers >= {low}")
        if self.num_robots > 16:
            raise ValueError(f"num_robots={self.num_robots} is out of range; allowed 1..16")
        if self.algo == "brax-ppo":
            unrolls = self.ppo.batch_size * self.ppo.num_minibatches
            if unrolls % self.num_envs:
                raise ValueError(
                    f"ppo.batch_size * ppo.num_minibatches = {unrolls} must be a multiple of "
                    f"num_envs={self.num_envs} (brax's PPO collects whole batches of unrolls)"
                )

    @property
    def num_timesteps(self) -> int:
        return self.total_ticks * self.num_envs

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def brax_config(env: EnvParams | None = None, **fields) -> BraxConfig:
    """A BraxConfig with dotted fields replaced, as `--set` gives them: {"ppo.entropy_cost": 0}."""
    base = BraxConfig() if env is None else BraxConfig(env=env)
    return override(base, fields) if fields else base


def make_env(config: BraxConfig) -> BraxTransport:
    return BraxTransport(config.num_robots, config.obstacles, config.env)


def _shared(config, env, seed, progress_fn) -> dict:
    """The arguments brax's PPO and SAC take alike."""
    return dict(
        environment=env,
        num_timesteps=config.num_timesteps,
        episode_length=int(config.env.max_steps),
        wrap_env_fn=wrap_for_training,
        num_envs=config.num_envs,
        num_evals=config.num_evals,
        num_eval_envs=config.num_eval_envs,
        deterministic_eval=True,
        seed=seed,
        progress_fn=progress_fn,
    )


def _ppo(config, env, seed, progress_fn):
    with quietly():
        from brax.training.agents.ppo import networks as ppo_networks
        from brax.training.agents.ppo import train as ppo

    s = config.ppo
    factory = functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=s.hidden,
        value_hidden_layer_sizes=s.hidden,
    )
    return ppo.train(
        **_shared(config, env, seed, progress_fn),
        learning_rate=s.learning_rate,
        entropy_cost=s.entropy_cost,
        discounting=s.discounting,
        gae_lambda=s.gae_lambda,
        unroll_length=s.unroll_length,
        batch_size=s.batch_size,
        num_minibatches=s.num_minibatches,
        num_updates_per_batch=s.num_updates_per_batch,
        clipping_epsilon=s.clipping_epsilon,
        reward_scaling=s.reward_scaling,
        max_grad_norm=s.max_grad_norm,
        normalize_observations=s.normalize_observations,
        network_factory=factory,
    )


def _sac(config, env, seed, progress_fn):
    with quietly():
        from brax.training.agents.sac import networks as sac_networks
        from brax.training.agents.sac import train as sac

    s = config.sac
    factory = functools.partial(sac_networks.make_sac_networks, hidden_layer_sizes=s.hidden)
    return sac.train(
        **_shared(config, env, seed, progress_fn),
        learning_rate=s.learning_rate,
        discounting=s.discounting,
        batch_size=s.batch_size,
        grad_updates_per_step=s.grad_updates_per_step,
        tau=s.tau,
        reward_scaling=s.reward_scaling,
        # At most half the budget, so that a short run (a test, a smoke run) still trains.
        min_replay_size=min(s.min_replay_size, config.num_timesteps // 2),
        max_replay_size=s.max_replay_size,
        normalize_observations=s.normalize_observations,
        network_factory=factory,
    )


def train(config: BraxConfig, seed: int, progress_fn=lambda step, metrics: None):
    """Trains one seed with brax: -> (make_policy, params, brax's last metrics).

    progress_fn(env_steps, metrics) is brax's: called at each of its `num_evals` evaluations.
    """
    trainer = _ppo if config.algo == "brax-ppo" else _sac
    return trainer(config, make_env(config), seed, progress_fn)


def greedy_policy(env: BraxTransport, make_policy, params) -> evaluation.Policy:
    """The trained policy as `evaluation.Policy`: (N, 31) observations -> (N, 2) wheel changes.

    Deterministic (the mode of brax's tanh-Gaussian), so the key it asks for is not used.
    """
    act = make_policy(params, deterministic=True)
    unused_key = jax.random.PRNGKey(0)

    def policy(obs, team):
        action, _ = act(jnp.reshape(obs, (1, -1)), unused_key)
        return env.wheel_delta(action[0])

    return policy


def evaluate_policy(env: BraxTransport, make_policy, params, keys) -> evaluation.EpisodeResult:
    """Greedy episodes of the trained policy on the layouts of `keys`, with their paths."""
    policy = greedy_policy(env, make_policy, params)
    return evaluation.evaluate(env.transport, env.params, policy, keys)


def score_policy(env: BraxTransport, make_policy, params, keys, count=None) -> evaluation.Outcome:
    """Greedy success and length of the trained policy on the first `count` layouts of `keys`
    (the test protocol, through the queue of episodes: `evaluation.outcomes`)."""
    policy = greedy_policy(env, make_policy, params)
    return evaluation.outcomes(env.transport, env.params, policy, keys, count=count)


def progress_row(step, metrics, num_envs, start) -> dict:
    """One metrics.jsonl row from brax's progress_fn arguments (its evaluation on fresh random
    layouts: not the test layouts, and not a score to report)."""
    row = {"tick": int(step) // num_envs, "env_steps": int(step), "wall_s": time.time() - start}
    for name, key in (
        ("episode_success", "eval/episode_success"),
        ("episode_reward", "eval/episode_reward"),
        ("episode_length", "eval/avg_episode_length"),
    ):
        if key in metrics:
            row[name] = float(metrics[key])
    return row


def save_policy(path: str, params) -> None:
    """Writes brax's (normalizer, policy, value) params with brax's own `model.save_params`;
    `brax.io.model.load_params(path)` reads them back for `make_policy`."""
    import os

    from brax.io import model

    os.makedirs(os.path.dirname(path), exist_ok=True)
    model.save_params(path, jax.device_get(params))
