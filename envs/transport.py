"""Collective transport: N foot-bots grip a payload and carry it to a goal past obstacles.

Observation of robot i, (31,) float32, in robot i's frame (x along its heading):
  [0:2]   robot -> goal vector / 15 m        (the farthest start is ~14 m away: values in ~[-1, 1])
  [2:4]   robot -> payload vector / 0.6 m    (a unit vector: the grip ring's radius is 0.6 m)
  [4]     |payload -> goal| / 15 m (redundant: [0:4] fix it). With params.stall_input, instead
          how long the payload has stood still: min(ticks moved < 1 mm each / 100, 1)
  [5:7]   own wheel speeds (left, right) / 10 cm/s
  [7:31]  24 proximity readings in [0, 1], the payload-facing ones (+-60 deg) zeroed
Action, (N, 2) float32: the change of (left, right) wheel speed this tick, cm/s, clipped to
  [-max_wheel_delta, max_wheel_delta]. Non-finite entries count as 0 (no change), so a NaN from a
  policy never reaches the state. `discrete_to_wheel_delta` maps the 9 discrete actions to it.
Reward, (N,) float32, plus goal_bonus on the arriving tick:
  "paper" = -2 + cos(payload->goal, payload displacement) - proximity term;
  "progress" = progress_scale * (decrease of the payload-goal distance, metres) - proximity term;
  "push" = progress_scale * ((1 - push_weight) * that decrease + push_weight * the distance robot
  i's wheels drove it towards the goal this tick) - proximity term: credit for its own part.
  With push_credit "moving", that drive is scaled by the payload's speed as a share of full
  speed, so robots that press a payload still against an obstacle earn nothing for it; with
  "unless_still", the full drive on any tick the payload moves at least STALL_STEP, none otherwise.
  Both subtract time_penalty each tick: with a reward that is positive while moving, arriving
  would end the income, and a learner may prefer to circle the goal (we saw it do so).
terminated: the payload centre is inside the goal disc. truncated: the time limit (or, with
  stall_limit, a payload stood still that long), not terminated.
State: `EnvState`. Step info: `StepInfo` (final observation before auto-reset, GSP label, ...).
"""

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxswarm.envs import dynamics, layouts, routes, sensors
from jaxswarm.envs import geometry as geo

OBSTACLES = ("0", "2", "4", "gate")
REWARDS = ("paper", "progress", "push")
PROGRESS_ROUTES = ("straight", "gate_opening", "around_obstacles", "shortest_path")
PROXIMITY_REDUCTIONS = ("mean", "sum")
PUSH_CREDITS = ("commanded", "moving", "unless_still")
OBSERVED_PROXIMITIES = ("sensor", "linear")
NUM_ACTIONS = 9
POSITION_SCALE = 15.0  # metres
WHEEL_SCALE = 10.0  # cm/s
SPEED_SCALE = 0.1  # m/s, the top speed, for the GK velocities
OBS_DIM = 7 + sensors.NUM_RAYS
# Metres of clearance under which `near_contact` counts the aggregate as touching: far above the
# 1e-7 m by which two roundings of one pose differ, far below a tick's 1 cm of travel.
CONTACT_MARGIN = 1e-4
# Radians by which the zeroed cone must pass `sensors.neighbour_cone` for `readings` to skip
# the other robots: far above float32 rounding of the directions, far below the 9 degrees by
# which 60 passes the 4 robots' 50.8.
_CONE_MARGIN = 1e-2


@struct.dataclass
class EnvParams:
    """What a run may change without changing shapes (a sweep can vmap the numeric leaves)."""

    max_steps: int = 2500  # ticks before truncation
    goal: Any = (4.5, 0.0)  # (2,) metres
    goal_radius: float = 2.0
    dt: float = 0.1  # seconds per tick
    max_wheel_speed: float = 10.0  # cm/s
    max_wheel_delta: float = 0.1  # cm/s per tick (paper); the authors' code used 1.0 or 0.5
    slip_weight: float = 10.0  # sideways slip resistance relative to rolling
    proximity_range: float = 2.0  # metres (paper); the authors' code mostly used 1.0
    payload_facing_half_angle: float = float(np.deg2rad(60.0))
    gate_opening: float = 4.0  # metres; the training loop lowers it from 9.7 for the curriculum
    # Static: without failures the step leaves out the failure draw and the failed-robot contacts.
    failures: bool = struct.field(pytree_node=False, default=False)
    failure_probability: float = 0.25
    failure_max_fraction: float = 0.75
    failure_max_tick: int = 2250
    progress_scale: float = 100.0  # reward per metre of progress ("progress", "push" rewards)
    push_weight: float = 0.5  # share of the robot's own push in the "push" reward
    # What a robot's push is: the travel its wheels command ("commanded"), which pays it for
    # pressing against an obstacle that holds the payload still; or that travel scaled by the
    # payload's speed as a share of full speed ("moving"), which pays only a push that moves it;
    # or the commanded travel on every tick the payload moves at least STALL_STEP ("unless_still"):
    # pressing a payload that an obstacle holds still earns nothing, any moving push its full share.
    push_credit: str = struct.field(pytree_node=False, default="commanded")
    goal_bonus: float = 0.0  # reward to every robot on the tick the payload reaches the goal
    time_penalty: float = 0.0  # subtracted every tick from the "progress" and "push" rewards
    min_displacement: float = 1e-4  # metres; below it the cosine term is 0
    reward: str = struct.field(pytree_node=False, default="paper")
    # What "progress" and "push" measure progress along (envs/routes.py): the straight line to
    # the goal; with a gate, the shortest route through its opening; round each cylinder alone
    # ("around_obstacles") or round all of them at once ("shortest_path"), and through the gate's
    # opening. A training reward only: the policy never sees the obstacles beyond its sensors.
    progress_route: str = struct.field(pytree_node=False, default="straight")
    proximity_model: str = struct.field(pytree_node=False, default="argos")
    # How the observation encodes each ray's distance: "sensor" gives the policy the readings of
    # proximity_model (the paper), which the reward and the team view use too. The ARGoS
    # response falls below 0.03 beyond 0.3 m, so a cylinder 1 m ahead reads almost as nothing;
    # "linear" gives the policy 1 - d / proximity_range instead, even over the whole range.
    observed_proximity: str = struct.field(pytree_node=False, default="sensor")
    proximity_reduction: str = struct.field(pytree_node=False, default="mean")
    # A reactive policy whose aggregate ends up pressed still against an obstacle sees the same
    # observation every tick and so stays there. With this, observation slot 4 (the payload's
    # distance to the goal, which slots 0-3 already fix) counts the ticks it has stood still.
    stall_input: bool = struct.field(pytree_node=False, default=False)
    # Training only: an episode whose payload has stood still this many ticks in a row is
    # truncated (0: never), so that a policy stuck in a pocket does not fill the replay buffer
    # with the same transition for the rest of the time limit. Scoring ignores it:
    # jaxswarm.evaluation always plays the whole time limit.
    stall_limit: int = struct.field(pytree_node=False, default=0)
    # Physics ticks per step: the action holds for this many ticks and the step's reward is
    # their sum, so that a decision covers more of the arena (at most 1 cm a tick) and a
    # discount reaches further in ticks. 1 is the paper's: a decision every tick. The time
    # limit, failures and stall counts stay in ticks.
    action_repeat: int = struct.field(pytree_node=False, default=1)

    @property
    def counts_stall(self) -> bool:
        """Whether states carry the stall count (EnvState.stall)."""
        return self.stall_input or self.stall_limit > 0


# The payload "stands still" on a tick it moves less than this (full speed is 1 cm a tick), and
# observation slot 4 reaches 1 after this many such ticks in a row.
STALL_STEP = 1e-3  # metres
STALL_TICKS = 100


def _stood_still(state, next_state):
    """() bool: whether the payload moved less than STALL_STEP over the tick."""
    return geo.safe_norm(next_state.payload_pos - state.payload_pos) < STALL_STEP


@struct.dataclass
class EnvState:
    payload_pos: jax.Array  # (2,) float32, world frame, metres
    payload_angle: jax.Array  # () float32, the aggregate's orientation, radians in [-pi, pi)
    robot_pos: jax.Array  # (N, 2) float32; a failed robot keeps the position where it let go
    robot_heading: jax.Array  # (N,) float32, radians, each robot's own
    wheel_speed: jax.Array  # (N, 2) float32, (left, right) cm/s
    fail_tick: jax.Array  # (N,) int32, tick at which the robot fails (layouts.NEVER if not)
    layout: layouts.Layout
    time: jax.Array  # () int32, ticks since reset
    # () int32, ticks in a row the payload moved less than STALL_STEP; only with stall_input or
    # stall_limit (None otherwise, so that states and checkpoints without it keep their leaves).
    stall: jax.Array | None = None
    # routes.cylinder_graph of the layout and goal, drawn with the layout (it costs several
    # ticks): only with progress_route="shortest_path", None otherwise, as `stall`. Replace a
    # state's layout with CollectiveTransport.with_layout, which redraws it.
    route_graph: routes.RouteGraph | None = None


@struct.dataclass
class TeamView:
    """What the coordination methods may share: GK's positions and velocities, GSP's broadcast."""

    robot_pos: jax.Array  # (N, 2) float32, world frame, metres
    robot_vel: jax.Array  # (N, 2) float32, world frame, m/s from the wheel commands; 0 if failed
    broadcast: jax.Array  # (N,) float32, mean of the 24 (masked) readings; 0 if failed
    attached: jax.Array  # (N,) bool


@struct.dataclass
class StepInfo:
    final_obs: jax.Array  # (N, 31) observation of the state reached, before any auto-reset
    final_team: TeamView  # team view of that state
    team: TeamView  # team view of the state returned (the next episode's first after a reset)
    heading_change: jax.Array  # () radians the aggregate turned this tick (the GSP label)
    attached: jax.Array  # (N,) bool, robots that gripped during this tick (transitions to keep)
    payload_pos: jax.Array  # (2,) payload centre reached, before any auto-reset


def discrete_to_wheel_delta(action, max_wheel_delta):
    """(...,) int in [0, 9) -> (..., 2) wheel change: every pair of {-1, 0, +1} * delta."""
    return jnp.stack([action // 3 - 1, action % 3 - 1], axis=-1).astype(jnp.float32) * (
        max_wheel_delta
    )


def mirror_observation(obs):
    """(..., 31) -> the observation each robot would have in the world mirrored in the line of
    its own heading: y components negated, left and right wheels swapped, the ray fan reversed
    (ray k at 7.5 + 15 k deg mirrors to -7.5 - 15 k = ray 23 - k). The physics, the sensors and
    every reward are symmetric under that mirror, so it maps a transition to another valid one."""
    return jnp.concatenate(
        [
            obs[..., 0:1],  # robot -> goal, x
            -obs[..., 1:2],  # robot -> goal, y
            obs[..., 2:3],  # robot -> payload, x
            -obs[..., 3:4],  # robot -> payload, y
            obs[..., 4:5],  # goal distance (or stall count): no direction
            obs[..., 6:7],  # the right wheel becomes the left
            obs[..., 5:6],
            obs[..., 7:][..., ::-1],  # rays
        ],
        axis=-1,
    )


def mirror_discrete_action(action):
    """(...,) int in [0, 9) -> the action with its left and right wheel changes swapped."""
    return (3 * (action % 3) + action // 3).astype(action.dtype)


def _route_graph(params, cylinders) -> routes.RouteGraph | None:
    """The visibility graph `shortest_path` routes along, for a state's layout (None unless
    params.progress_route is "shortest_path")."""
    if params.progress_route != "shortest_path":
        return None
    return routes.cylinder_graph(jnp.asarray(params.goal, jnp.float32), cylinders)


def _observed_model(params) -> str:
    """The proximity model of the readings in the observation (params.observed_proximity)."""
    if params.observed_proximity == "sensor":
        return params.proximity_model
    return params.observed_proximity


def _check_choice(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"{name}={value!r} is not allowed; choose one of {allowed}")


def _check_range(name, value, lo, hi=np.inf, lo_open=False):
    below = value <= lo if lo_open else value < lo
    if below or value > hi:
        left = "(" if lo_open else "["
        raise ValueError(f"{name}={value!r} is out of range; allowed {left}{lo}, {hi}]")


class CollectiveTransport:
    """The environment: pure `reset` and `step`, jit- and vmap-able; see the module docstring."""

    # Whether `envs.batch` may run the contact solver only where the motion `touches` something
    # (a physics that resolves contacts its own way sets it False).
    sparse_contacts = True

    def __init__(self, num_robots: int = 4, obstacles: str = "2"):
        if not isinstance(num_robots, int | np.integer) or not 1 <= num_robots <= 16:
            raise ValueError(f"num_robots={num_robots!r} is out of range; allowed integers 1..16")
        _check_choice("obstacles", str(obstacles), OBSTACLES)
        self.num_robots = int(num_robots)
        self.obstacles = str(obstacles)
        self.num_cylinders = {"0": 0, "2": 2, "4": 4, "gate": 0}[self.obstacles]
        self.has_gate = self.obstacles == "gate"
        self.ring_angle = 2 * jnp.pi * jnp.arange(self.num_robots) / self.num_robots

    @property
    def default_params(self) -> EnvParams:
        return EnvParams()

    @property
    def obs_dim(self) -> int:
        return OBS_DIM

    def check_params(self, params: EnvParams) -> EnvParams:
        """Raises ValueError naming the field for any value outside what the model supports."""
        _check_choice("reward", params.reward, REWARDS)
        _check_choice("progress_route", params.progress_route, PROGRESS_ROUTES)
        _check_choice("proximity_model", params.proximity_model, sensors.PROXIMITY_MODELS)
        _check_choice("observed_proximity", params.observed_proximity, OBSERVED_PROXIMITIES)
        _check_choice("proximity_reduction", params.proximity_reduction, PROXIMITY_REDUCTIONS)
        _check_choice("push_credit", params.push_credit, PUSH_CREDITS)
        if not isinstance(params.action_repeat, int) or params.action_repeat < 1:
            raise ValueError(
                f"action_repeat={params.action_repeat!r} is not allowed; it must be an integer "
                ">= 1 (physics ticks per step; 1 acts every tick)"
            )
        if not isinstance(params.stall_limit, int) or params.stall_limit < 0:
            raise ValueError(
                f"stall_limit={params.stall_limit!r} is not allowed; it must be an integer "
                ">= 0 (ticks; 0 never cuts an episode short)"
            )
        concrete = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
        for name, lo, hi, lo_open in [
            ("max_steps", 1, np.inf, False),
            ("goal_radius", 0.0, np.inf, True),
            ("dt", 0.0, 1.0, True),
            ("max_wheel_speed", 0.0, 100.0, True),
            ("max_wheel_delta", 0.0, 100.0, True),
            ("slip_weight", 1.0, 1e6, False),
            ("proximity_range", 0.0, 20.0, True),
            ("payload_facing_half_angle", 0.0, float(np.pi), False),
            ("gate_opening", 1.5, layouts.ARENA_HEIGHT, False),
            ("failure_probability", 0.0, 1.0, False),
            ("failure_max_fraction", 0.0, 1.0, False),
            ("failure_max_tick", 0, np.inf, False),
            ("min_displacement", 0.0, 1.0, False),
            ("push_weight", 0.0, 1.0, False),
        ]:
            value = concrete[name]
            if isinstance(value, jax.core.Tracer):
                continue
            value = np.asarray(value)
            if value.ndim == 0:
                _check_range(name, value.item(), lo, hi, lo_open)
        goal = np.asarray(params.goal, dtype=np.float32)
        if goal.shape[-1:] != (2,) or np.any(np.abs(goal) > np.asarray(geo.ARENA_HALF_EXTENT)):
            raise ValueError(f"goal={params.goal!r} must be an (x, y) inside the arena")
        return params

    # ----------------------------------------------------------------------------------------
    # reset

    def reset(self, key, params: EnvParams):
        """key -> (obs (N, 31), state)."""
        state = self._initial_state(key, params)
        obs, _ = self._observe(state, params)
        return obs, state

    def new_episode(self, key, params: EnvParams):
        """key -> (obs (N, 31), state, team view): a fresh episode, as a reset step returns it."""
        return self._starting(self._initial_state(key, params), params)

    def episode_from(self, state: EnvState, params: EnvParams):
        """state -> (obs, state, team view) of a new episode that starts in `state`'s pose and
        layout: its clock and stall count at 0, a failed robot still failed and the others
        failing as many ticks on as they would have."""
        state = state.replace(
            time=jnp.zeros_like(state.time),
            fail_tick=jnp.where(
                state.fail_tick == layouts.NEVER, layouts.NEVER, state.fail_tick - state.time
            ),
            stall=None if state.stall is None else jnp.zeros_like(state.stall),
        )
        return self._starting(state, params)

    def with_layout(self, state: EnvState, layout: layouts.Layout, params: EnvParams):
        """state -> the state with `layout` in place of its own, and the route graph redrawn
        for it: the reset's graph belongs to the old layout, and rewards paid along it would
        route round obstacles that are no longer there."""
        return state.replace(layout=layout, route_graph=_route_graph(params, layout.cylinders))

    def _starting(self, state, params):
        """An episode's first state -> (obs, state, team view), from one ray cast."""
        obs, readings = self._observe(state, params)
        return obs, state, self.team_view(state, params, readings)

    def _initial_state(self, key, params):
        key_pos, key_angle, key_obstacles, key_fail = jax.random.split(key, 4)
        payload_pos = jax.random.uniform(
            key_pos, (2,), minval=layouts.PAYLOAD_START_LO, maxval=layouts.PAYLOAD_START_HI
        )
        payload_angle = jax.random.uniform(key_angle, (), minval=-jnp.pi, maxval=jnp.pi)
        robot_pos = payload_pos + dynamics.grip_offsets(payload_angle, self.ring_angle)
        to_payload = payload_pos - robot_pos
        heading = jnp.arctan2(to_payload[:, 1], to_payload[:, 0])
        key_cyl, key_gate = jax.random.split(key_obstacles)
        cylinders = layouts.sample_cylinders(key_cyl, payload_pos, self.num_cylinders)
        if self.has_gate:
            gate_lo, gate_hi = layouts.sample_gate(key_gate, payload_pos, params.gate_opening)
        else:
            gate_lo, gate_hi = layouts.no_gate()
        if params.failures:
            fail_tick = layouts.sample_failure_ticks(
                key_fail,
                self.num_robots,
                params.failure_probability,
                params.failure_max_fraction,
                params.failure_max_tick,
            )
        else:
            fail_tick = jnp.full((self.num_robots,), layouts.NEVER, jnp.int32)
        return EnvState(
            payload_pos=payload_pos,
            payload_angle=payload_angle,
            robot_pos=robot_pos,
            robot_heading=heading,
            wheel_speed=jnp.zeros((self.num_robots, 2)),
            fail_tick=fail_tick,
            layout=layouts.Layout(cylinders=cylinders, gate_lo=gate_lo, gate_hi=gate_hi),
            time=jnp.zeros((), jnp.int32),
            stall=jnp.zeros((), jnp.int32) if params.counts_stall else None,
            route_graph=_route_graph(params, cylinders),
        )

    # ----------------------------------------------------------------------------------------
    # observation

    def attached(self, state: EnvState) -> jax.Array:
        """(N,) bool: robots still gripping at the state's tick."""
        return state.time < state.fail_tick

    def readings(self, state: EnvState, params: EnvParams, model: str | None = None) -> jax.Array:
        """(N, 24) proximity readings with the payload-facing rays zeroed; `model` (static)
        replaces params.proximity_model."""
        model = params.proximity_model if model is None else model
        return self._sensed(state, params, (model,))[0]

    def _sensed(self, state: EnvState, params: EnvParams, models=None) -> tuple:
        """The readings of one ray cast in each of `models` (static; by default the sensor's
        own, params.proximity_model, then the observation's, params.observed_proximity): a
        tuple of (N, 24) arrays, payload-facing rays zeroed."""
        if models is None:
            _check_choice("observed_proximity", params.observed_proximity, OBSERVED_PROXIMITIES)
            models = (params.proximity_model, _observed_model(params))
        attached = self.attached(state)
        facing = sensors.payload_facing(
            state.robot_pos,
            state.robot_heading,
            state.payload_pos,
            params.payload_facing_half_angle,
        )

        def masked(see_robots):
            distance = sensors.ray_distances(
                state.robot_pos, state.robot_heading, state.layout, self.has_gate, see_robots
            )
            # A failed robot has let go: nothing is "payload-facing" for it, but it senses
            # nothing.
            hidden = facing | ~attached[:, None]
            values = {
                model: jnp.where(
                    hidden, 0.0, sensors.reading(distance, params.proximity_range, model)
                )
                for model in dict.fromkeys(models)
            }
            return tuple(values[model] for model in models)

        # Without failures every robot grips the ring, and with 4 or fewer robots the rays that
        # could meet another robot are all payload-facing ones, zeroed anyway: skipping the
        # robots leaves every reading as it was and saves 3 of the 5 discs a ray is cast at
        # with 2 cylinders. (As in the contacts, failed robots count only with failures on.)
        cone = sensors.neighbour_cone(self.num_robots)
        if params.failures or self.num_robots < 2 or cone >= np.pi / 2:
            return masked(True)
        return jax.lax.cond(
            params.payload_facing_half_angle > cone + _CONE_MARGIN,
            lambda: masked(False),
            lambda: masked(True),
        )

    def _observe(self, state, params, sensed=None):
        """-> (obs (N, 31), readings (N, 24)); `sensed`: `_sensed(state, params)`, when known
        already."""
        readings, seen = self._sensed(state, params) if sensed is None else sensed
        goal = jnp.asarray(params.goal, jnp.float32)
        heading = state.robot_heading
        to_goal = geo.rotate(goal - state.robot_pos, -heading) / POSITION_SCALE
        to_payload = geo.rotate(state.payload_pos - state.robot_pos, -heading) / geo.RING_RADIUS
        distance = geo.norm(goal - state.payload_pos) / POSITION_SCALE
        if params.stall_input:
            if state.stall is None:
                raise ValueError(
                    "stall_input=True needs a state reset with it (its `stall` count is None)"
                )
            distance = jnp.minimum(state.stall / STALL_TICKS, 1.0)
        obs = jnp.concatenate(
            [
                to_goal,
                to_payload,
                jnp.broadcast_to(distance, (self.num_robots, 1)),
                state.wheel_speed / WHEEL_SCALE,
                seen,
            ],
            axis=-1,
        )
        return obs.astype(jnp.float32), readings

    def team_view(self, state: EnvState, params: EnvParams, readings=None) -> TeamView:
        """Shared quantities of the state: see `TeamView`."""
        if readings is None:
            readings = self.readings(state, params)
        attached = self.attached(state)
        forward = jnp.mean(state.wheel_speed, axis=-1) / 100.0
        velocity = geo.unit(state.robot_heading) * (forward * attached)[:, None]
        broadcast = jnp.where(attached, jnp.mean(readings, axis=-1), 0.0)
        return TeamView(state.robot_pos, velocity, broadcast, attached)

    # ----------------------------------------------------------------------------------------
    # step

    def step(self, key, state: EnvState, action, params: EnvParams):
        """One tick with auto-reset.

        Returns (obs, state, reward, terminated, truncated, info): obs and state are the next
        episode's first ones when the episode ended; `info.final_obs` keeps the last observation.
        """
        final_obs, next_state, reward, terminated, truncated, info = self.step_no_reset(
            state, action, params
        )
        obs, state, info = self.auto_reset(
            key, terminated | truncated, final_obs, next_state, info, params
        )
        return obs, state, reward, terminated, truncated, info

    def auto_reset(self, key, done, obs, state: EnvState, info, params: EnvParams):
        """The second half of `step`: where `done`, a new episode drawn with `params`.

        A caller may pass other params than the step's: the training loop's gate curriculum
        resets with the opening that counts the episodes ending on this very tick.
        Returns (obs, state, info) with `info.team` the view of the state returned.
        """
        reset_obs, reset_state, reset_team = self.new_episode(key, params)
        state = jax.tree.map(lambda r, s: jnp.where(done, r, s), reset_state, state)
        obs = jnp.where(done, reset_obs, obs)
        team = jax.tree.map(lambda r, s: jnp.where(done, r, s), reset_team, info.final_team)
        return obs, state, info.replace(team=team)

    def step_no_reset(self, state: EnvState, action, params: EnvParams, moved=None):
        """One step (params.action_repeat ticks of the same action) without auto-reset
        (evaluation uses it); same returns as `step`.

        moved: this tick's `_move(state, action, params)` when the caller has it already
        (`envs.batch` solves contacts only where they happen); only with action_repeat 1.
        """
        if moved is not None and params.action_repeat != 1:
            raise ValueError("a precomputed move is for single ticks; action_repeat must be 1")
        if params.stall_limit and state.stall is None:
            raise ValueError(
                "stall_limit > 0 needs a state reset with it (its `stall` count is None)"
            )
        if params.action_repeat == 1:
            next_state, reward, terminated, heading_change, attached, sensed = self._tick(
                state, action, params, moved
            )
        else:

            def tick(carry, _):
                state, reward, terminated, heading_change = carry
                ticked, r, term, turn, *_ = self._tick(state, action, params)
                # A step whose episode ended on an earlier tick stays where it ended.
                ended = terminated | (state.time >= params.max_steps)
                if params.stall_limit:
                    ended = ended | (state.stall >= params.stall_limit)
                state = jax.tree.map(lambda old, new: jnp.where(ended, old, new), state, ticked)
                live = ~ended
                return (
                    state,
                    reward + r * live,
                    terminated | (term & live),
                    heading_change + turn * live,
                ), None

            start = (state, jnp.zeros(self.num_robots), jnp.array(False), jnp.zeros(()))
            (next_state, reward, terminated, heading_change), _ = jax.lax.scan(
                tick, start, None, length=params.action_repeat
            )
            attached, sensed = self.attached(state), None
        obs, readings = self._observe(next_state, params, sensed)
        out_of_time = next_state.time >= params.max_steps
        if params.stall_limit:
            out_of_time = out_of_time | (next_state.stall >= params.stall_limit)
        truncated = out_of_time & ~terminated
        team = self.team_view(next_state, params, readings)
        info = StepInfo(
            final_obs=obs,
            final_team=team,
            team=team,
            heading_change=heading_change,
            attached=attached,
            payload_pos=next_state.payload_pos,
        )
        return obs, next_state, reward, terminated, truncated, info

    def _tick(self, state, action, params, moved=None):
        """One physics tick: -> (state, reward (N,), terminated, heading change, attached,
        the state's `_sensed` readings). moved: `_move`'s result, when known already."""
        if moved is None:
            moved = self._move(state, action, params)
        next_state, heading_change, attached = moved
        sensed = self._sensed(next_state, params)
        readings = sensed[0]
        goal = jnp.asarray(params.goal, jnp.float32)
        terminated = geo.norm(next_state.payload_pos - goal) < params.goal_radius
        # With a reward that is positive while moving, arriving ends the income: the bonus makes
        # arriving worth more than circling (0 in the paper, whose reward is negative every tick).
        reward = self._reward(state, next_state, readings, params) + params.goal_bonus * terminated
        return next_state, reward, terminated, heading_change, attached, sensed

    def _wheels(self, state, action, params):
        """Applies the wheel changes: -> (attached (N,), wheels (N, 2) cm/s, forward speed (N,)
        m/s, spin (N,) rad/s)."""
        attached = self.attached(state)
        action = jnp.where(jnp.isfinite(action), action, 0.0)
        action = jnp.clip(action, -params.max_wheel_delta, params.max_wheel_delta)
        wheels = jnp.clip(
            state.wheel_speed + action, -params.max_wheel_speed, params.max_wheel_speed
        )
        wheels = wheels * attached[:, None]
        forward = jnp.mean(wheels, axis=-1) / 100.0  # m/s
        spin = (wheels[:, 1] - wheels[:, 0]) / 100.0 / geo.WHEEL_BASE  # rad/s
        return attached, wheels, forward, spin

    def _free_motion(self, state, action, params):
        """The tick's motion before contacts: -> (attached (N,), wheels (N, 2), spin (N,),
        payload position (2,) and angle () where the wheels alone would take it)."""
        attached, wheels, forward, spin = self._wheels(state, action, params)
        offsets = dynamics.grip_offsets(state.payload_angle, self.ring_angle)
        twist = dynamics.payload_twist(
            offsets, state.robot_heading, forward, attached, params.slip_weight
        )
        moved_pos = state.payload_pos + twist[:2] * params.dt
        moved_angle = state.payload_angle + twist[2] * params.dt
        return attached, wheels, spin, moved_pos, moved_angle

    def _aggregate(self, state, attached, payload_pos, payload_angle, params):
        """The contact solver's arguments for the aggregate at a pose: bodies (1 + N, 2), radii,
        active, and the world's obstacles."""
        robots = payload_pos + dynamics.grip_offsets(payload_angle, self.ring_angle)
        bodies = jnp.concatenate([payload_pos[None], robots], axis=0)
        radius = jnp.concatenate(
            [jnp.array([geo.PAYLOAD_RADIUS]), jnp.full((self.num_robots,), geo.ROBOT_RADIUS)]
        )
        active = jnp.concatenate([jnp.ones(1), attached.astype(jnp.float32)])
        return bodies, radius, active, self._obstacles(state, attached, params.failures)

    def near_contact(self, state, attached, params) -> jax.Array:
        """() bool: whether the aggregate's bounding disc lies within CONTACT_MARGIN of anything.

        `envs.batch` moves every environment with contacts=False first and runs the contact
        solver again only where the result is near contact: elsewhere the solver would have moved
        nothing. The bounding disc (every attached robot lies inside it) makes the test one disc
        against the world instead of 1 + N bodies, and errs only towards solving; the margin
        covers the rounding between the two ways of computing the pose.
        attached: (N,) the robots that gripped during the tick (`StepInfo.attached`).
        """
        depth = dynamics.max_penetration(
            state.payload_pos[None],
            jnp.array([geo.AGGREGATE_RADIUS + CONTACT_MARGIN]),
            jnp.ones(1),
            self._obstacles(state, attached, params.failures),
        )
        return depth > 0.0

    def _move(self, state, action, params, contacts=True):
        """Applies the wheel changes, moves the aggregate: -> (state, heading change, attached).

        contacts: static; False skips the contact solver, for motion that touches nothing
        (there the solver shifts the aggregate by exactly zero; see `near_contact`).
        """
        attached, wheels, spin, moved_pos, moved_angle = self._free_motion(state, action, params)
        if contacts:
            shift, residual = dynamics.resolve_contacts(
                *self._aggregate(state, attached, moved_pos, moved_angle, params)
            )
            # A contact the pushes could not settle keeps the aggregate where it was, which was
            # clear.
            settled = residual <= dynamics.CONTACT_TOLERANCE
            moved_pos = moved_pos + shift
        else:
            settled = jnp.array(True)
        payload_pos = jnp.where(settled, moved_pos, state.payload_pos)
        payload_angle = geo.wrap_angle(jnp.where(settled, moved_angle, state.payload_angle))
        heading_change = geo.wrap_angle(payload_angle - state.payload_angle)
        robot_pos = jnp.where(
            attached[:, None],
            payload_pos + dynamics.grip_offsets(payload_angle, self.ring_angle),
            state.robot_pos,
        )
        next_state = state.replace(
            payload_pos=payload_pos,
            payload_angle=payload_angle,
            robot_pos=robot_pos,
            robot_heading=geo.wrap_angle(state.robot_heading + spin * params.dt * attached),
            wheel_speed=wheels,
            time=state.time + 1,
        )
        return self._count_stall(state, next_state), heading_change, attached

    def _count_stall(self, state, next_state):
        """next_state with its stall count (EnvState.stall) carried on, if it has one."""
        if state.stall is None:
            return next_state
        still = _stood_still(state, next_state)
        return next_state.replace(stall=jnp.where(still, state.stall + 1, 0))

    def _obstacles(self, state, attached, include_failed=True):
        layout = state.layout
        return (
            layout.cylinders,
            layout.gate_lo if self.has_gate else None,
            layout.gate_hi if self.has_gate else None,
            state.robot_pos if include_failed else None,
            (~attached).astype(jnp.float32),
        )

    def penetration(self, state: EnvState) -> jax.Array:
        """() metres: deepest overlap of the aggregate with anything (for tests; 0 is clear)."""
        attached = self.attached(state)
        bodies = jnp.concatenate([state.payload_pos[None], state.robot_pos], axis=0)
        radius = jnp.concatenate(
            [jnp.array([geo.PAYLOAD_RADIUS]), jnp.full((self.num_robots,), geo.ROBOT_RADIUS)]
        )
        active = jnp.concatenate([jnp.ones(1), attached.astype(jnp.float32)])
        return dynamics.max_penetration(bodies, radius, active, self._obstacles(state, attached))

    def _route(self, pos, goal, layout, params, graph=None):
        """(the unit direction the payload should head in (2,), how far it still has to go ())
        along params.progress_route, for the "progress" and "push" rewards. `graph`: the
        layout's routes.cylinder_graph (EnvState.route_graph), for both ends of a tick."""
        _check_choice("progress_route", params.progress_route, PROGRESS_ROUTES)
        gate = (layout.gate_lo, layout.gate_hi) if self.has_gate else (None, None)
        if params.progress_route == "around_obstacles":

            def length(at):
                return routes.around_obstacles(at, goal, layout.cylinders, *gate)

            return routes.heading(length, pos)
        if params.progress_route == "shortest_path":

            def length(at):
                return routes.shortest_path(at, goal, layout.cylinders, graph, *gate)

            return routes.heading(length, pos)
        target, distance = goal, geo.safe_norm(goal - pos)
        if params.progress_route == "gate_opening" and self.has_gate:
            target, distance = routes.gate_waypoint(pos, goal, layout.gate_lo, layout.gate_hi)
        to_target = target - pos
        return to_target / jnp.maximum(geo.safe_norm(to_target), 1e-6), distance

    def _reward(self, state, next_state, readings, params):
        _check_choice("proximity_reduction", params.proximity_reduction, PROXIMITY_REDUCTIONS)
        if params.proximity_reduction == "mean":
            proximity = jnp.mean(readings, axis=-1)
        else:
            proximity = jnp.sum(readings, axis=-1)
        goal = jnp.asarray(params.goal, jnp.float32)
        displacement = next_state.payload_pos - state.payload_pos
        to_goal = goal - state.payload_pos
        if params.reward == "paper":
            moved = geo.safe_norm(displacement)
            cosine = jnp.sum(to_goal * displacement) / (
                jnp.maximum(moved, params.min_displacement)
                * jnp.maximum(geo.safe_norm(to_goal), 1e-6)
            )
            direction_term = jnp.where(moved >= params.min_displacement, cosine, 0.0)
            return -2.0 + direction_term - proximity
        graph = None
        if params.progress_route == "shortest_path":
            graph = state.route_graph
            if graph is None:  # a state reset with another route, or built by hand
                graph = _route_graph(params, state.layout.cylinders)
        direction, distance = self._route(state.payload_pos, goal, state.layout, params, graph)
        _, next_distance = self._route(next_state.payload_pos, goal, state.layout, params, graph)
        progress = distance - next_distance
        if params.reward == "progress":
            return params.progress_scale * progress - proximity - params.time_penalty
        if params.reward != "push":
            raise ValueError(f"reward={params.reward!r} is not allowed; choose one of {REWARDS}")
        # Each robot's wheel-commanded travel this tick along the direction its route leads.
        forward = jnp.mean(next_state.wheel_speed, axis=-1) / 100.0 * params.dt
        push = forward * (geo.unit(state.robot_heading) @ direction)
        if params.push_credit == "moving":
            full_speed = params.max_wheel_speed / 100.0 * params.dt  # metres a tick
            push = push * jnp.minimum(geo.safe_norm(displacement) / full_speed, 1.0)
        elif params.push_credit == "unless_still":
            push = jnp.where(_stood_still(state, next_state), 0.0, push)
        mixed = (1.0 - params.push_weight) * progress + params.push_weight * push
        return params.progress_scale * mixed - proximity - params.time_penalty
