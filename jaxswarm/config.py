"""Typed, frozen run configuration: defaults are the paper's; `strong_config` is the CLI's default.

Every field can be set from the command line as `--set section.field=value` (see `override`).
"""

import dataclasses
import json
from typing import Any

from jaxswarm.envs import EnvParams
from jaxswarm.envs.transport import OBSTACLES
from jaxswarm.learners import DDPGConfig, DQNConfig, GSPConfig, td3_config
from jaxswarm.methods import METHODS, MIRRORED

ALGOS = ("dqn", "ddqn", "ddpg", "td3")
DISCRETE_ALGOS = ("dqn", "ddqn")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run (a batch of environments, one shared policy, optionally GSP).

    Attributes:
      algo: "dqn", "ddqn", "ddpg" or "td3".
      method: "ic", "gk" or "gsp" (SPEC section 2).
      obstacles: "0", "2", "4" or "gate".
      num_robots: robots around the payload.
      num_envs: environments stepped together; each tick adds num_envs * num_robots transitions.
      total_ticks: ticks of the whole batch (env steps = total_ticks * num_envs).
      updates_per_tick: learning iterations per tick (the paper: 1).
      learning_starts: ticks of acting before the first update.
      reward_scale: multiplies every stored reward (1 = the paper).
      gate_curriculum: shrink the gate's opening from gate_start_opening by gate_shrink every
        gate_every finished episodes (counted over the batch) down to env.gate_opening.
      gsp_label_scale: the GSP label is heading change (radians per tick) times this, so that
        it spans about [-1, 1] (the top turn rate is ~0.017 rad per tick at 10 cm/s).
      chunk_ticks: ticks per compiled chunk; between chunks the CLI reports and checkpoints.
      eval_every: chunks between greedy evaluations on the test layouts (0: only at the end).
      lr_anneal: the learner's learning rates fall linearly to a tenth over the run's updates.
      store_terminal: keep the transitions that reach the goal (False: drop them, as the
        authors' code does).
      policy_ema_tau: the greedy policy (evaluation, the saved result) acts with a Polyak
        average of the learner's params, moved this fraction towards them every tick; None
        acts with the last iterate (the paper). Exploration always acts with the last iterate.
      n_step: the replay stores n-step returns (1: one-step, the paper), cut at episode ends.
      select_every: chunks between scorings of the greedy policy on `select_layouts` layouts
        of evaluation.SELECTION (and once at the end); the best-scoring one is kept and is the
        run's result (early stopping on layouts that nothing is reported on). 0: the result is
        the last iterate (the paper).
      select_from: the tick from which those scorings begin (the last one, at the end, always
        comes): a policy that scored best early rarely stays best, and with 8 robots a scoring
        costs as much as a chunk of training. 0: from the first chunk.
      select_layouts: how many selection layouts each scoring plays.
      layout_replay: the probability that a new training episode starts from the key of an
        earlier one that timed out (jaxswarm.layout_replay; 0: every episode draws a fresh
        layout, the paper). Scoring never replays.
      layout_replay_size: how many timed-out start keys the replay keeps (a ring).
      stuck_starts: the probability that a new training episode starts in the state an earlier
        one was truncated in, short of the goal (jaxswarm.stuck_starts: the pocket a policy got
        stuck in, with `env.stall_limit`; 0: every episode starts fresh, the paper). Scoring
        never does. Not with layout_replay.
      stuck_starts_size: how many such states are kept (a ring).
      replay_priority: prioritised replay's exponent alpha (jaxswarm.prioritised_replay: each
        transition drawn in proportion to its last |TD error| ** alpha); 0: uniform draws, the
        paper. DQN and DDQN only.
      replay_correction: the importance weights' exponent beta at the start; it rises
        linearly to 1 at the run's end.
      mirror_augment: each sampled transition is, with probability 1/2, replaced by its mirror
        image (the world reflected in the robot's heading line: `methods.mirror_policy_input`,
        left and right wheels swapped in the action), which the physics, sensors and rewards
        make just as valid; the policy learns the task's left-right symmetry for free, with no
        more updates. IC and GSP only. False: the replay as stored (the paper).
    """

    algo: str = "td3"
    method: str = "gsp"
    obstacles: str = "2"
    num_robots: int = 4
    num_envs: int = 1
    total_ticks: int = 1_000_000
    updates_per_tick: int = 1
    learning_starts: int = 100
    reward_scale: float = 1.0
    gate_curriculum: bool = True
    gate_start_opening: float = 9.7
    gate_shrink: float = 0.5
    gate_every: int = 50
    gsp_label_scale: float = 60.0
    chunk_ticks: int = 2000
    eval_every: int = 0
    lr_anneal: bool = False
    store_terminal: bool = True
    n_step: int = 1
    policy_ema_tau: float | None = None
    select_every: int = 0
    select_from: int = 0
    select_layouts: int = 200
    layout_replay: float = 0.0
    layout_replay_size: int = 256
    stuck_starts: float = 0.0
    stuck_starts_size: int = 64
    replay_priority: float = 0.0
    replay_correction: float = 0.4
    mirror_augment: bool = False
    env: EnvParams = dataclasses.field(default_factory=EnvParams)
    dqn: DQNConfig = dataclasses.field(default_factory=DQNConfig)
    ddqn: DQNConfig = dataclasses.field(default_factory=lambda: DQNConfig(double=True))
    ddpg: DDPGConfig = dataclasses.field(default_factory=DDPGConfig)
    td3: DDPGConfig = dataclasses.field(default_factory=td3_config)
    gsp: GSPConfig = dataclasses.field(default_factory=GSPConfig)

    def __post_init__(self):
        _choice("algo", self.algo, ALGOS)
        _choice("method", self.method, METHODS)
        _choice("obstacles", self.obstacles, OBSTACLES)
        _int_at_least("num_robots", self.num_robots, 1)
        if self.num_robots > 16:
            raise ValueError(f"num_robots={self.num_robots} is out of range; allowed 1..16")
        if self.method == "gk" and self.num_robots < 2:
            raise ValueError("method='gk' needs num_robots >= 2: there are no others to know")
        _int_at_least("num_envs", self.num_envs, 1)
        _int_at_least("total_ticks", self.total_ticks, 0)
        _int_at_least("updates_per_tick", self.updates_per_tick, 0)
        _int_at_least("learning_starts", self.learning_starts, 0)
        _int_at_least("chunk_ticks", self.chunk_ticks, 1)
        _int_at_least("gate_every", self.gate_every, 1)
        _int_at_least("eval_every", self.eval_every, 0)
        _int_at_least("select_every", self.select_every, 0)
        _int_at_least("select_from", self.select_from, 0)
        _int_at_least("select_layouts", self.select_layouts, 1)
        _int_at_least("n_step", self.n_step, 1)
        _share_of_new_episodes("layout_replay", self.layout_replay)
        _int_at_least("layout_replay_size", self.layout_replay_size, self.num_envs)
        _share_of_new_episodes("stuck_starts", self.stuck_starts)
        _int_at_least("stuck_starts_size", self.stuck_starts_size, self.num_envs)
        if self.stuck_starts and self.layout_replay:
            raise ValueError(
                f"stuck_starts={self.stuck_starts!r} and layout_replay={self.layout_replay!r} "
                "cannot both be set: each decides how new training episodes start"
            )
        for name in ("replay_priority", "replay_correction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name}={getattr(self, name)!r} is out of range; allowed [0, 1]")
        if self.replay_priority and self.algo not in DISCRETE_ALGOS:
            raise ValueError(
                f"replay_priority={self.replay_priority!r} needs algo in {DISCRETE_ALGOS}, not "
                f"{self.algo!r}: only DQN's update reports each transition's TD error"
            )
        _choice("mirror_augment", self.mirror_augment, (False, True))
        if self.mirror_augment and self.method not in MIRRORED:
            raise ValueError(
                f"mirror_augment=True needs method in {MIRRORED}, not {self.method!r}: GK's "
                "world-frame positions cannot be mirrored from the policy input alone"
            )
        if self.policy_ema_tau is not None and not 0.0 < self.policy_ema_tau <= 1.0:
            raise ValueError(
                f"policy_ema_tau={self.policy_ema_tau!r} is out of range; allowed None or (0, 1]"
            )
        # The carry counts ticks, updates and finished episodes in int32.
        limit = 2**31 - 1
        most_ticks = limit // max(self.num_envs, self.updates_per_tick)
        if self.total_ticks > most_ticks:
            raise ValueError(
                f"total_ticks={self.total_ticks} is beyond what the int32 counters hold; allowed "
                f"at most {most_ticks} with num_envs={self.num_envs} and "
                f"updates_per_tick={self.updates_per_tick} (episodes and updates count to 2**31-1)"
            )
        if not self.reward_scale > 0:
            raise ValueError(f"reward_scale={self.reward_scale} is out of range; allowed > 0")
        if not self.gsp_label_scale > 0:
            raise ValueError(f"gsp_label_scale={self.gsp_label_scale} is out of range; allowed > 0")
        if self.num_envs * self.num_robots > self.learner.buffer_size:
            raise ValueError(
                f"{self.algo}.buffer_size={self.learner.buffer_size} is smaller than one tick's "
                f"transitions (num_envs * num_robots = {self.num_envs * self.num_robots})"
            )

    @property
    def learner(self) -> DQNConfig | DDPGConfig:
        """The hyperparameters of the chosen algorithm."""
        return getattr(self, self.algo)

    @property
    def discrete(self) -> bool:
        return self.algo in DISCRETE_ALGOS

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, default=str)


def _choice(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"{name}={value!r} is not allowed; choose one of {allowed}")


def _int_at_least(name, value, low):
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise ValueError(f"{name}={value!r} is out of range; allowed integers >= {low}")


def _share_of_new_episodes(name, value):
    """A probability for new training episodes, below 1 so that fresh layouts keep coming."""
    if not 0.0 <= value < 1.0:
        raise ValueError(
            f"{name}={value!r} is out of range; allowed [0, 1) (a probability, below 1 so "
            "that fresh layouts keep coming)"
        )


# The fast preset's learner settings, shared by the algorithms of each family.
_FAST_ACTOR_CRITIC = dict(
    gamma=0.99,
    batch_size=256,
    buffer_size=500_000,
    hidden=(256, 256),
    actor_lr=3e-4,
    critic_lr=3e-4,
    tau=5e-3,
    critic_weight_decay=0.0,
    exploration="gaussian",
    gaussian_std=0.2,
)
_FAST_Q_LEARNING = dict(
    gamma=0.99,
    batch_size=256,
    buffer_size=500_000,
    lr=3e-4,
    epsilon_decay=1.0 / 20_000,
    epsilon_end=0.05,
    target_update_every=500,
)


def fast_config(**fields) -> TrainConfig:
    """What makes this task learnable in minutes on two CPU cores (the paper grid's preset).

    Each deviation from the paper is a field; docs/FIDELITY.md lists them with the reasons: the
    "push" reward with a time penalty instead of the paper's direction-only reward, a wheel
    change bound of 1 cm/s per tick (the authors' code) instead of 0.1, gamma 0.99, 32
    environments, larger batches, smaller networks and annealed learning rates.
    """
    base = TrainConfig(
        num_envs=32,
        total_ticks=36_000,
        lr_anneal=True,
        learning_starts=500,
        env=EnvParams(reward="push", max_wheel_delta=1.0, progress_scale=100.0, time_penalty=1.0),
        td3=td3_config(**_FAST_ACTOR_CRITIC),
        ddpg=DDPGConfig(**_FAST_ACTOR_CRITIC),
        dqn=DQNConfig(**_FAST_Q_LEARNING),
        ddqn=DQNConfig(double=True, **_FAST_Q_LEARNING),
        gsp=GSPConfig(mode="ddpg", hidden=(64, 64), buffer_size=100_000, batch_size=256),
    )
    return override(base, fields) if fields else base


def strong_config(**fields) -> TrainConfig:
    """The CLI's default: the fast preset plus what the lever runs of benchmarks/README.md
    showed to learn more from each update, and a longer budget that still fits the 2-core
    machine's minutes (docs/FIDELITY.md lists every field that departs from the paper).

    Over the fast preset: 3-step returns, LayerNorm in the Q network and the critics (and a
    DQN and DDQN learning rate of 1e-3 instead of 3e-4), 60k
    ticks, so that the gate's curriculum reaches its final opening with half the run left,
    constant learning rates for TD3 (it is still learning when its shorter grid budget ends),
    TD3 exploration noise of 0.3 of the bound instead of 0.2 (it learns sooner), a hinge on
    TD3's pre-tanh actions past 3 (an actor pinned at the wheel bound hears almost nothing from
    its critic; the hinge pulls it back and leaves any other actor alone),
    progress along the shortest path round every cylinder and through the gate's opening rather
    than straight at the goal (a training reward only: a gap between cylinders too narrow for
    the payload is no way through; not for TD3, `_STRONG_PER_ALGO`), linear ray readings in the
    policy's observation (a cylinder seen from 2 m, not 0.3; the reward keeps the ARGoS
    readings), GSP batches of 100, the paper's size, not 256 (GSP learns as well from them,
    and a chunk takes a fifth less time; not for DDPG, `_STRONG_PER_ALGO`), and the run's
    result is its best greedy policy on 200 selection layouts, scored every 3 chunks, not its
    last iterate (TD3's greedy policy can collapse in the last 2000 ticks).
    """
    base = fast_config(
        n_step=3,
        total_ticks=60_000,
        select_every=3,
        select_layouts=200,
        **{
            "dqn.layer_norm": True,
            "dqn.lr": 1e-3,
            "ddqn.layer_norm": True,
            "ddqn.lr": 1e-3,
            "ddpg.critic_layer_norm": True,
            "td3.critic_layer_norm": True,
            "td3.lr_anneal": False,
            # wider exploration: TD3-GSP on 4 cylinders, five paired seeds, +5.1 points on the
            # validation layouts, every seed ahead (strong-td3-gsp-4-std03; 0.1 lost 5, and
            # 0.4 lost 0.7, strong-td3-gsp-4-std04)
            "td3.gaussian_std": 0.3,
            # the actor hinge: pulls back only actions within 0.5% of the wheel bound
            "td3.actor_preactivation_penalty": 1e-3,
            "td3.actor_preactivation_margin": 3.0,
            "env.progress_route": "shortest_path",
            "env.observed_proximity": "linear",
            "gsp.batch_size": 100,
        },
    )
    # Only for an algorithm named: brax's trainers take the preset's environment, algo unset.
    base = override(base, _STRONG_PER_ALGO.get(fields.get("algo"), {}))
    return override(base, fields) if fields else base


# What one algorithm learns best with where the others differ, chosen on the validation layouts
# (benchmarks/README.md, "Learning levers"). TD3 heads straight at the goal, through the gate's
# opening: with the shortest path round the cylinders, TD3-GSP on 4 cylinders scored 8 points
# lower over 3 paired seeds (strong-td3-gsp-4-gate-route), where DQN-IC scored 1.75 higher
# over ten. On the gate the two routes are one. DDPG's GSP network keeps batches of 256: DDPG
# trains a third of DQN's ticks, and at 100 two of DDPG-GSP's five seeds on 4 cylinders collapsed
# (7.2 points lower on average, strong-ddpg-gsp-4-gspbatch256 and -s34); TD3-GSP scored about the
# same at both (+1.0 on the gate, +2.5 on 4 cylinders, five seeds each: strong-td3-gsp-gate-
# gspbatch256 and -s34, strong-td3-gsp-4-gspbatch256), so it takes the cheaper 100.
_STRONG_PER_ALGO = {
    "td3": {"env.progress_route": "gate_opening"},
    "ddpg": {"gsp.batch_size": 256},
}


def paper_config(**fields) -> TrainConfig:
    """The paper's hyperparameters and reward (SPEC sections 4 and 9), one environment."""
    base = TrainConfig()
    return override(base, fields) if fields else base


PRESETS = {"strong": strong_config, "fast": fast_config, "paper": paper_config}


def _convert(text: str, current: Any, name: str):
    """Parses a command-line value to the type of the field's current value."""
    try:
        if isinstance(current, bool):
            if text.lower() in ("1", "true", "yes", "on"):
                return True
            if text.lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if isinstance(current, int):
            return int(float(text)) if float(text).is_integer() else int(text)
        if isinstance(current, float):
            return float(text)
        if isinstance(current, tuple) or current is None:
            value = json.loads(text)
            return tuple(value) if isinstance(value, list) else value
        return text
    except ValueError:
        kind = type(current).__name__
        if isinstance(current, tuple):
            kind += f" (write it as a JSON list, e.g. {json.dumps(list(current))})"
        raise ValueError(f"{name}={text!r} is not a valid {kind}") from None


def override(config, fields: dict, prefix: str = ""):
    """A copy of a (nested) frozen config with dotted fields replaced: {"td3.gamma": 0.9}.

    `prefix` is the dotted path to `config` inside the top-level one, so that an error names
    the field as the user wrote it ("td3.gamma", not "gamma")."""
    direct, nested = {}, {}
    names = {f.name for f in dataclasses.fields(config)}
    for key, value in fields.items():
        head, _, rest = key.partition(".")
        if head not in names:
            raise ValueError(
                f"unknown config field {prefix + key!r}; fields of {type(config).__name__}: "
                f"{sorted(names)}"
            )
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            current = getattr(config, head)
            direct[head] = (
                _convert(value, current, prefix + key) if isinstance(value, str) else value
            )
    for head, sub in nested.items():
        direct[head] = override(getattr(config, head), sub, prefix=f"{prefix}{head}.")
    try:
        return dataclasses.replace(config, **direct)
    except ValueError as error:
        # A nested config's own checks start with its bare field ("gamma=1.5 is ..."): name
        # the field as the user wrote it.
        if prefix and not str(error).startswith(prefix):
            raise ValueError(prefix + str(error)) from None
        raise
