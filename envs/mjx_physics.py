"""The same arena stepped by MuJoCo MJX: full rigid-body dynamics and MuJoCo's soft contacts.

The planar step (`dynamics`) is quasi-static: each tick the payload's twist is the weighted
least-squares fit of the wheel commands, and contacts are resolved by projection. Here the twist
is a state instead, and forces move it:

- The payload is a body with planar joints (slide x, slide y, hinge yaw). The gripping robots are
  bodies welded to it on the grip ring (a sphere each), so the aggregate is one rigid body.
- Each robot's drive is a force model of its wheels at its grip point: traction along its heading
  that pulls the point's forward speed towards the wheel command, and a stiffer resistance to
  sideways slip (`slip_weight` times the traction gain). Without contacts the forces vanish exactly
  at the planar step's twist (the same weighted least-squares normal equations), which the twist
  approaches with a time constant of about total_mass / drive_gain.
- Walls are planes, cylinders are spheres (of their radius, centred in the robots' plane) and the
  gate's pieces are boxes, on mocap bodies placed from the episode's Layout. Only explicit contact
  pairs (aggregate against world) exist, of geom pairs that MJX supports (sphere-plane,
  sphere-sphere, sphere-box), frictionless so that the aggregate slides along what it meets.

Headings, wheel speeds, sensors, rewards and resets are those of `CollectiveTransport`: only the
aggregate's motion differs. Robot failures are not modelled here (a failed robot would become a
body of its own).
"""

import contextlib
import dataclasses
import io

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxswarm.envs import geometry as geo
from jaxswarm.envs import layouts
from jaxswarm.envs.transport import CollectiveTransport, EnvParams, EnvState


def _import_mujoco():
    with contextlib.redirect_stdout(io.StringIO()):  # mjx prints a line when warp is missing
        import mujoco
        from mujoco import mjx
    return mujoco, mjx


mujoco, mjx = _import_mujoco()


@dataclasses.dataclass(frozen=True)
class MjxSettings:
    """What the MJX scene adds to the planar model's constants (masses in kg, SI units)."""

    substeps: int = 10  # MuJoCo steps per tick of EnvParams.dt
    payload_mass: float = 2.0
    robot_mass: float = 1.8  # a foot-bot
    # Traction gain, N per m/s of forward-speed error: the twist settles in about
    # total_mass / (num_robots * drive_gain) seconds (5 ms for 4 robots), a twentieth of a tick.
    drive_gain: float = 500.0


@struct.dataclass
class MjxState(EnvState):
    # (3,) float32: vx, vy (m/s, world frame), yaw rate (rad/s). Keyword-only, as it follows
    # EnvState's fields with defaults.
    payload_velocity: jax.Array = struct.field(kw_only=True)


def _scene_xml(num_robots, num_cylinders, has_gate, settings: MjxSettings, timestep: float):
    hx, hy = (float(v) for v in np.asarray(geo.ARENA_HALF_EXTENT))
    ring = 2 * np.pi * np.arange(num_robots) / num_robots
    grip = geo.RING_RADIUS * np.stack([np.cos(ring), np.sin(ring)], axis=-1)
    robots = "".join(
        f'<body name="robot{i}" pos="{x} {y} 0">'
        f'<geom name="robot{i}" type="sphere" size="{geo.ROBOT_RADIUS}" '
        f'mass="{settings.robot_mass}"/></body>'
        for i, (x, y) in enumerate(grip)
    )
    walls = {
        "wall_west": (f"{-hx} 0 0", "1 0 0"),
        "wall_east": (f"{hx} 0 0", "-1 0 0"),
        "wall_south": (f"0 {-hy} 0", "0 1 0"),
        "wall_north": (f"0 {hy} 0", "0 -1 0"),
    }
    wall_geoms = "".join(
        f'<geom name="{name}" type="plane" pos="{pos}" zaxis="{axis}" size="0 0 1"/>'
        for name, (pos, axis) in walls.items()
    )
    # Far outside the arena until placed: an unused mocap body meets nothing.
    cylinders = "".join(
        f'<body name="cylinder{k}" mocap="true" pos="0 {100 + 10 * k} 0">'
        f'<geom name="cylinder{k}" type="sphere" size="{geo.CYLINDER_RADIUS}"/></body>'
        for k in range(num_cylinders)
    )
    gate = "".join(
        f'<body name="gate{k}" mocap="true" pos="{-100 - 10 * k} 0 0"><geom name="gate{k}" '
        f'type="box" size="{geo.GATE_HALF_THICKNESS} {layouts.ARENA_HEIGHT / 2} 1"/></body>'
        for k in range(2 if has_gate else 0)
    )
    moving = ["payload"] + [f"robot{i}" for i in range(num_robots)]
    static = list(walls) + [f"cylinder{k}" for k in range(num_cylinders)]
    static += ["gate0", "gate1"] if has_gate else []  # sphere-box pairs cost the most
    pairs = "".join(f'<pair geom1="{m}" geom2="{s}"/>' for m in moving for s in static)
    return f"""
<mujoco model="collective_transport">
  <option timestep="{timestep}" gravity="0 0 0" integrator="Euler"/>
  <default><geom contype="0" conaffinity="0" condim="1"/><pair condim="1"/></default>
  <worldbody>
    {wall_geoms}
    <body name="payload">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <geom name="payload" type="sphere" size="{geo.PAYLOAD_RADIUS}"
            mass="{settings.payload_mass}"/>
      {robots}
    </body>
    {cylinders}
    {gate}
  </worldbody>
  <contact>{pairs}</contact>
</mujoco>
"""


def build_model(num_robots, num_cylinders, has_gate, settings: MjxSettings, dt: float):
    """-> (mujoco.MjModel, mjx.Model) of the arena with `num_cylinders` placeable cylinders and,
    when `has_gate`, the gate's two placeable pieces."""
    xml = _scene_xml(num_robots, num_cylinders, has_gate, settings, dt / settings.substeps)
    model = mujoco.MjModel.from_xml_string(xml)
    return model, mjx.put_model(model)


def mocap_positions(layout: layouts.Layout, num_cylinders: int, has_gate: bool = True):
    """(num_cylinders + 2 has_gate, 3) mocap positions of the layout's cylinders and gate pieces.

    Each gate piece is a fixed box one arena high; it is placed with its inner end at the
    piece's inner end, so the part beyond the arena's wall is out of reach. An empty piece (lo
    == hi) goes entirely beyond the wall.
    """
    cylinders = jnp.concatenate(
        [layout.cylinders[:num_cylinders], jnp.zeros((num_cylinders, 1))], axis=-1
    )
    if not has_gate:
        return cylinders
    half = layouts.ARENA_HEIGHT / 2
    # The south piece (running up from the south wall) first, whichever order the layout lists
    # them in; an empty piece sits at its own wall, so the lower centre is the south one.
    centre_y = layout.gate_lo[:, 1] + layout.gate_hi[:, 1]
    order = jnp.where(centre_y[0] > centre_y[1], jnp.array([1, 0]), jnp.array([0, 1]))
    lo, hi = layout.gate_lo[order], layout.gate_hi[order]
    x = (lo[:, 0] + hi[:, 0]) / 2
    present = jnp.all(hi > lo, axis=-1)
    south_top = jnp.where(present[0], hi[0, 1], -half)
    north_bottom = jnp.where(present[1], lo[1, 1], half)
    gate = jnp.stack(
        [
            jnp.stack([jnp.where(present[0], x[0], -100.0), south_top - half, 0.0]),
            jnp.stack([jnp.where(present[1], x[1], -110.0), north_bottom + half, 0.0]),
        ]
    )
    return jnp.concatenate([cylinders, gate], axis=0)


def drive_terms(payload_angle, ring_angle, heading, forward_speed, attached, params, gain):
    """The wheels' generalised force on (x, y, yaw) as b - A qvel: -> b (3,), A (3, 3).

    Robot i pushes at its grip point with gain * W_i (v_cmd_i - v_i), W_i = h h^T + slip_weight
    n n^T, v_i = J_i qvel: the terms of the planar step's least-squares fit, so A^-1 b is its twist
    and the force vanishes there.
    """
    offsets = geo.RING_RADIUS * geo.unit(payload_angle + ring_angle)  # (N, 2)
    along = geo.unit(heading)
    across = jnp.stack([-along[:, 1], along[:, 0]], axis=-1)
    w = along[:, :, None] * along[:, None, :] + params.slip_weight * (
        across[:, :, None] * across[:, None, :]
    )
    w = gain * w * attached[:, None, None]
    perp = jnp.stack([-offsets[:, 1], offsets[:, 0]], axis=-1)
    jac = jnp.concatenate(
        [jnp.broadcast_to(jnp.eye(2), (heading.shape[0], 2, 2)), perp[:, :, None]], -1
    )  # (N, 2, 3): qvel -> grip point velocity
    a = jnp.einsum("nki,nkl,nlj->ij", jac, w, jac)
    b = jnp.einsum("nki,nkl,nl->i", jac, w, along * forward_speed[:, None])
    return b, a


def implicit_drive(qvel, b, a, mass, timestep):
    """The drive force at the end of a substep's velocity (backward Euler on the linear damping
    b - A qvel), which stays stable at any gain: the stiff sideways term would not explicitly."""
    predicted = jnp.linalg.solve(mass + timestep * a, mass @ qvel + timestep * b)
    return b - a @ predicted


class MjxTransport(CollectiveTransport):
    """CollectiveTransport whose aggregate moves under MuJoCo MJX dynamics (see the module)."""

    physics = "mjx"
    sparse_contacts = False  # MuJoCo finds and resolves its own contacts

    def __init__(self, num_robots: int = 4, obstacles: str = "2", settings=None, dt=None):
        super().__init__(num_robots, obstacles)
        self.settings = settings or MjxSettings()
        self._dt = float(EnvParams().dt if dt is None else dt)
        self.mj_model, self.model = build_model(
            self.num_robots, self.num_cylinders, self.has_gate, self.settings, self._dt
        )
        # The aggregate's (3, 3) mass matrix on (x, y, yaw): it is the same in every pose.
        data = mujoco.MjData(self.mj_model)
        mujoco.mj_forward(self.mj_model, data)
        mass = np.zeros((self.mj_model.nv, self.mj_model.nv))
        mujoco.mj_fullM(self.mj_model, data, mass)
        self.mass_matrix = jnp.asarray(mass, jnp.float32)

    def check_params(self, params: EnvParams) -> EnvParams:
        params = super().check_params(params)
        if params.failures:
            raise ValueError("failures=True is not modelled by physics='mjx'; use 'planar'")
        dt = params.dt
        if not isinstance(dt, jax.core.Tracer) and abs(float(dt) - self._dt) > 1e-12:
            raise ValueError(
                f"dt={float(dt)!r} differs from the MJX scene's {self._dt}; build MjxTransport "
                "with dt= to match"
            )
        return params

    def _initial_state(self, key, params):
        state = super()._initial_state(key, params)
        fields = {f.name: getattr(state, f.name) for f in dataclasses.fields(state)}
        return MjxState(**fields, payload_velocity=jnp.zeros(3))

    def _move(self, state, action, params):
        attached, wheels, forward, spin = self._wheels(state, action, params)
        data = mjx.make_data(self.model).replace(
            qpos=jnp.concatenate([state.payload_pos, state.payload_angle[None]]),
            qvel=state.payload_velocity,
            mocap_pos=mocap_positions(state.layout, self.num_cylinders, self.has_gate),
        )

        timestep = params.dt / self.settings.substeps

        def substep(data, _):
            # The headings are the tick's start ones throughout, as in the planar step, whose
            # Euler update turns them only at the tick's end.
            b, a = drive_terms(
                data.qpos[2], self.ring_angle, state.robot_heading, forward, attached, params,
                self.settings.drive_gain,
            )  # fmt: skip
            force = implicit_drive(data.qvel, b, a, self.mass_matrix, timestep)
            return mjx.step(self.model, data.replace(qfrc_applied=force)), None

        data, _ = jax.lax.scan(substep, data, None, length=self.settings.substeps)
        payload_pos, payload_angle = data.qpos[:2], geo.wrap_angle(data.qpos[2])
        heading_change = geo.wrap_angle(payload_angle - state.payload_angle)
        robot_pos = payload_pos + geo.RING_RADIUS * geo.unit(payload_angle + self.ring_angle)
        next_state = state.replace(
            payload_pos=payload_pos,
            payload_angle=payload_angle,
            payload_velocity=data.qvel,
            robot_pos=robot_pos,
            robot_heading=geo.wrap_angle(state.robot_heading + spin * params.dt * attached),
            wheel_speed=wheels,
            time=state.time + 1,
        )
        return self._count_stall(state, next_state), heading_change, attached
