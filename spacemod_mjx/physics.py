"""One control interval of the pursuer and evader: burn, then coast.

Who computes what, and why:
- MJX holds the robot (the padded template of ``mjcf.py``) and computes the
  generalised forces of its thruster and wheel actuators: the net force and
  the torque r x F of every off-centre nozzle, from the real site geometry.
  Those forces are linear in the actuator inputs, and in body axes they do not
  depend on the attitude, so one batched MJX forward pass per episode (one
  lane per actuator, :func:`actuator_wrench`) gives the wrench matrix that a
  call at every burn substep would recompute. The robot's free joint is
  pinned at the origin with zero velocity for that call, so MJX never sees a
  large coordinate (the floating origin and Galilean boost of DESIGN.md).
- Translation is integrated outside MJX, relative to a circular reference
  orbit, with the float32-safe RK4/Encke scheme of ``orbit.py``.
- Rotation is integrated with the splitting of ``attitude.py``, which stays
  stable when a lopsided body tumbles; MuJoCo's explicit gyroscopic term does
  not (see that module).
- The evader is a point mass (exact for a sphere with no torque), integrated
  the same way as the pursuer's translation.

Everything here is pure and unbatched: vmap over environments, and over a
batched ``mjx.Model`` for a population of bodies.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
from flax import struct
from spacemod_mjx._mjx import mjx

from spacemod_mjx import attitude, loops, morphology, orbit, vec
from spacemod_mjx import genome as G
from spacemod_mjx import mjcf
from spacemod_mjx.config import MorphologyConfig, PhysicsConfig


@struct.dataclass
class Body:
    """Per-morphology constants, derived from the genome on the device.

    mass: [] kg. inertia: [3, 3] kg m^2 about the centre of mass, body axes.
    moments: [3], axes: [3, 3] its principal moments and axes (columns).
    push: [M, 3] unit direction each thruster slot pushes the body (body
    axes), zero in slots without a thruster. axis_force: [6] N available along
    +X -X +Y -Y +Z -Z (the paper's T_s q+ and T_s q-). impulse_budget: [] N s,
    I_sp g0 m_f n_energy. thrust: [] N per thruster.
    """

    mass: jax.Array
    inertia: jax.Array
    moments: jax.Array
    axes: jax.Array
    push: jax.Array
    axis_force: jax.Array
    impulse_budget: jax.Array
    thrust: jax.Array


# One program per genome shape: run op by op, the body's few hundred small
# operations cost a fresh process ~1.2 s of CPU compiling each first time.
@functools.partial(jax.jit, static_argnames=("morph", "phys"))
def body_from_genome(g: G.Genome, morph: MorphologyConfig = MorphologyConfig(),
                     phys: PhysicsConfig = PhysicsConfig()) -> Body:
    mp = morphology.mass_properties(g, morph)
    th = morphology.thrusters(g, morph)
    q_plus, q_minus = morphology.thrust_counts(g)
    axis_force = jnp.stack([q_plus, q_minus], axis=-1).reshape(6) * morph.thrust
    n_energy = morphology.type_counts(g)[G.ENERGY]
    moments, axes = attitude.principal_frame(mp.inertia)
    return Body(
        mass=mp.mass.astype(jnp.float32), inertia=mp.inertia, moments=moments, axes=axes,
        push=-th.exhaust, axis_force=axis_force.astype(jnp.float32),
        impulse_budget=(phys.specific_impulse * orbit.G0 * phys.fuel_per_energy_module
                        * n_energy).astype(jnp.float32),
        thrust=jnp.float32(morph.thrust),
    )


@struct.dataclass
class SimState:
    """State of one pursuer-evader pair.

    steps: int32 [] control intervals completed; time is steps * p.
    ref: the reference orbit (the evader's initial circular orbit).
    pursuer, evader: orbit.RelState relative to the reference point.
    q: [4] robot attitude (body to inertial); w: [3] body rates, rad/s.
    q_target: [4] attitude the wheels hold, relative to the guidance frame
    (identity: body axes along the frame's axes; see :func:`attitude_target`).
    impulse: [] N s of propellant impulse spent.
    evader_impulse: [] N s the evader has spent.
    wrench: [6, A] the robot's force and torque in body axes per unit input
    of each actuator (:func:`actuator_wrench` of its model).
    """

    steps: jax.Array
    ref: orbit.ReferenceOrbit
    pursuer: orbit.RelState
    evader: orbit.RelState
    q: jax.Array
    w: jax.Array
    q_target: jax.Array
    impulse: jax.Array
    evader_impulse: jax.Array
    wrench: jax.Array


@struct.dataclass
class StepInfo:
    """What one control interval did. impulse: [] N s spent by the pursuer;
    mean_force: [3] inertial N, its net force averaged over the interval;
    max_rate: [] rad/s, the largest body rate seen in the interval;
    distance: [S] m, pursuer-evader distance after each of the S substeps, so
    that a pass through a thin shell between two control steps is seen."""

    impulse: jax.Array
    mean_force: jax.Array
    max_rate: jax.Array
    distance: jax.Array


def relative_position(state: SimState):
    """Pursuer minus evader, m: [3] (both compensated halves included)."""
    p, e = state.pursuer, state.evader
    return (p.rho - e.rho) + (p.rho_c - e.rho_c)


def relative_velocity(state: SimState):
    """Pursuer minus evader velocity, m/s: [3]."""
    p, e = state.pursuer, state.evader
    return (p.v - e.v) + (p.v_c - e.v_c)


def separation(state: SimState):
    """Pursuer-evader distance, m: []."""
    return vec.norm(relative_position(state))


def to_local(ref: orbit.ReferenceOrbit, t, rho, v):
    """ECI relative position and velocity [3], [3] -> the local frame at t
    (``orbit.lvlh``), velocity as seen in that turning frame."""
    frame = orbit.lvlh(ref, t)
    return attitude.mv(frame, rho), attitude.mv(frame, v - jnp.cross(ref.mean_motion * frame[2], rho))


def local_relative_state(state: SimState, phys: PhysicsConfig):
    """Pursuer minus evader in the local frame: (position [3] m, velocity [3] m/s)."""
    t = state.steps.astype(jnp.float32) * phys.control_interval
    return to_local(state.ref, t, relative_position(state), relative_velocity(state))


def fuel_used_kg(state: SimState, phys: PhysicsConfig = PhysicsConfig()):
    return state.impulse / (phys.specific_impulse * orbit.G0)


def guidance_frame(ref: orbit.ReferenceOrbit, t, phys: PhysicsConfig):
    """Axes of the demand and of the attitude target at t: [3, 3] rows, ECI."""
    if phys.guidance_frame == "lvlh":
        return orbit.lvlh(ref, t)
    return jnp.eye(3)


def attitude_target(state: SimState, t, phys: PhysicsConfig):
    """Attitude the wheels hold at t, and its rate in ECI: ([4], [3] rad/s)."""
    frame = guidance_frame(state.ref, t, phys)
    q = attitude.quat_mul(attitude.mat_to_quat(frame.T), state.q_target)
    rate = state.ref.mean_motion * frame[2] if phys.guidance_frame == "lvlh" else jnp.zeros(3)
    return q, rate


def throttles(body: Body, q, demand, frame=None):
    """Allocate a force demand to the thrusters: [M] in [0, 1].

    demand: [3] in [-1, 1] per axis of ``frame`` ([3, 3] rows in ECI; the
    inertial axes if None), a fraction of what the body can push along that
    axis. It is turned into body axes with the current attitude; every thruster
    whose push direction has a positive share of the demand fires at that
    share, so along each signed body axis the force is the demand times the
    force available there.
    """
    d = jnp.clip(demand, -1.0, 1.0)
    d_body = attitude.mv(attitude.quat_to_mat(q).T, d if frame is None else attitude.mv(frame.T, d))
    return jnp.clip(attitude.mv(body.push, d_body), 0.0, 1.0)


def actuator_wrench(model: mjx.Model) -> jax.Array:
    """Force (N) and torque (N m) on the robot, both in body axes, per unit
    input of each actuator: [6, A], thrusters first, then the wheels.

    From MJX itself: ``qfrc_actuator`` of the free joint with one actuator on
    at a time, at the identity attitude, where the joint's world-frame linear
    dofs are body axes (its rotational dofs are body axes always). Each input
    is set to the top of its control range, within which the force is linear.

    MJX's matrix products run at full float32 precision here whatever
    ``jax_default_matmul_precision`` says: on a GPU the default lets XLA use
    TF32, whose 10-bit mantissa put torques off by 2e-3 of their size on an
    H200. The pass runs at most once per episode (the trainer's auto-reset
    carries the matrix over to the next episode of the same body), so its
    cost does not matter.
    """
    with jax.default_matmul_precision("highest"):
        data = mjx.make_data(model)
        top = model.actuator_ctrlrange[:, 1]
        pinned = data.replace(qpos=data.qpos.at[mjcf.ROBOT_QPOS].set(jnp.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])),
                              qvel=data.qvel.at[mjcf.ROBOT_QVEL].set(0.0))
        one = lambda ctrl: mjx.forward(model, pinned.replace(ctrl=ctrl)).qfrc_actuator[mjcf.ROBOT_QVEL]
        per_input = jax.vmap(one)(jnp.diag(top)) / top[:, None]
    return per_input.T.astype(jnp.float32)


def _evader_thrust(state: SimState, phys: PhysicsConfig, h):
    """The fleeing evader's acceleration [3] and impulse [] over a substep h."""
    away = -relative_position(state)
    scale = jnp.clip((phys.evader_impulse - state.evader_impulse) / (phys.evader_thrust * h + 1e-12), 0.0, 1.0)
    accel = scale * phys.evader_thrust / phys.evader_mass * away / jnp.maximum(vec.norm(away), 1e-6)
    return accel, scale * phys.evader_thrust * h


def _translate(ref, t, s: orbit.RelState, accel, h, gravity: bool) -> orbit.RelState:
    if gravity:
        return orbit.step(ref, t, s, accel, h)
    # Constant acceleration alone: exact.
    return s.replace(rho=s.rho + s.v * h + 0.5 * accel * h * h, v=s.v + accel * h)


def _wheel_law(body: Body, phys: PhysicsConfig, q_t, rate_t):
    """The wheels' PD law: (q, w, s, h) -> [3] body torque held for h seconds,
    against the target attitude q_t [4] carried s seconds on at its ECI rate
    rate_t [3]. Sampled once per substep (s = 0), or by the rotation
    integrator in each of its steps (``wheel_law_step`` "rotation")."""
    speed = vec.norm(rate_t)
    axis = rate_t / jnp.maximum(speed, 1e-30)

    def law(q, w, s, h):
        target = attitude.quat_mul(attitude.axis_angle(axis, speed * s), q_t)
        w_t = attitude.mv(attitude.quat_to_mat(q).T, rate_t)
        return attitude.pd_torque(q, w, target, body.inertia, phys.attitude_bandwidth, phys.wheel_torque, h, w_t)
    return law


def _fuel_scale(body: Body, state: SimState, request):
    """Fraction of a requested impulse [] the remaining propellant allows."""
    remaining = jnp.maximum(body.impulse_budget - state.impulse, 0.0)
    return jnp.where(request > 0, jnp.minimum(1.0, remaining / jnp.maximum(request, 1e-12)), 0.0)


def _forces(body: Body, phys: PhysicsConfig, state: SimState, t, h, demand, burning, target=None):
    """Net force [3] (inertial, N), body torque [3] (N m) and impulse spent [] (N s)
    for one substep of length h starting at t. target: (q_t [4], rate_t [3])
    from :func:`attitude_target` at t, for the rigid dynamics."""
    if phys.dynamics == "paper":
        frame = guidance_frame(state.ref, t, phys)
        bound = jnp.maximum(body.axis_force[0::2], body.axis_force[1::2])
        force = jnp.where(burning, attitude.mv(frame.T, jnp.clip(demand, -1.0, 1.0) * bound), 0.0)
        request = vec.norm(force) * h
        scale = _fuel_scale(body, state, request)
        return force * scale, jnp.zeros(3), scale * request
    q_t, rate_t = target
    if phys.attitude_control and phys.wheel_law_step == "substep":
        wheels = _wheel_law(body, phys, q_t, rate_t)(state.q, state.w, 0.0, h)
    else:
        wheels = jnp.zeros(3)
    if not burning:
        # Only the wheels act: their torque is the actuator input itself.
        return jnp.zeros(3), wheels, 0.0
    u = throttles(body, state.q, demand, guidance_frame(state.ref, t, phys))
    error = vec.norm(attitude.attitude_error(state.q, q_t))
    u = jnp.where(error > phys.thrust_inhibit_angle, 0.0, u)
    request = vec.total(u) * body.thrust * h
    scale = _fuel_scale(body, state, request)
    wrench = attitude.mv(state.wrench, jnp.concatenate([u * scale, wheels]))
    return attitude.mv(attitude.quat_to_mat(state.q), wrench[:3]), wrench[3:], scale * request


def _substep(body: Body, phys: PhysicsConfig, fleeing,
             state: SimState, t, h, demand, burning: bool):
    """Advance both bodies by h seconds. demand: [3]; burning: static bool;
    fleeing: as for :func:`control_step`.

    Returns (state, (impulse [], force * h [3] inertial, rate [])).
    """
    q, w = state.q, state.w
    if phys.dynamics == "paper":
        force, torque, spent = _forces(body, phys, state, t, h, demand, burning)
    else:
        target = attitude_target(state, t, phys)
        force, torque, spent = _forces(body, phys, state, t, h, demand, burning, target)
        law = None
        if phys.attitude_control and phys.wheel_law_step == "rotation":
            law = _wheel_law(body, phys, *target)
        dt = phys.rotation_dt if burning or phys.coast_rotation_dt is None else phys.coast_rotation_dt
        q, w = attitude.rotation_step(q, w, torque, body.moments, body.axes, h,
                                      max(1, math.ceil(h / dt - 1e-9)), law)
    a_e, spent_e = jnp.zeros(3), 0.0
    if burning and fleeing is not False:
        a_e, spent_e = _evader_thrust(state, phys, h)
        if fleeing is not True:
            # Traced: bodies of both environments in one program (envs/pursuit.py).
            a_e, spent_e = jnp.where(fleeing, a_e, 0.0), jnp.where(fleeing, spent_e, 0.0)
    pursuer = _translate(state.ref, t, state.pursuer, force / body.mass, h, phys.gravity)
    evader = _translate(state.ref, t, state.evader, a_e, h, phys.gravity)
    state = state.replace(pursuer=pursuer, evader=evader, q=q, w=w,
                          impulse=jnp.minimum(state.impulse + spent, body.impulse_budget),
                          evader_impulse=state.evader_impulse + spent_e)
    return state, (jnp.asarray(spent, jnp.float32), force * h, vec.norm(w), separation(state))


def control_step(body: Body, phys: PhysicsConfig, fleeing,
                 state: SimState, demand) -> tuple[SimState, StepInfo]:
    """One interval p: burn_time under ``demand`` ([3] in [-1, 1] along the
    guidance frame's axes, see :func:`throttles`), then coast.

    ``fleeing`` makes the evader thrust away from the pursuer during its own
    burn, as in MEEnv: a Python bool (static), or a traced bool [] where one
    program steps bodies of both environments (the evader's thrust is then
    computed for all and kept where it is true).
    """
    t0 = state.steps.astype(jnp.float32) * phys.control_interval
    h_burn = phys.burn_time / phys.burn_substeps
    h_coast = (phys.control_interval - phys.burn_time) / phys.coast_substeps

    def phase(state, n, h, start, burning):
        def one(state, j):
            t = start + j.astype(jnp.float32) * h
            return _substep(body, phys, fleeing, state, t, h, demand, burning)
        return loops.scan(one, state, jnp.arange(n), unroll=phys.substep_unroll)

    state, (imp_b, f_b, rate_b, d_b) = phase(state, phys.burn_substeps, h_burn, t0, True)
    state, (imp_c, f_c, rate_c, d_c) = phase(state, phys.coast_substeps, h_coast, t0 + phys.burn_time, False)
    info = StepInfo(impulse=jnp.sum(imp_b) + jnp.sum(imp_c),
                    mean_force=(jnp.sum(f_b, 0) + jnp.sum(f_c, 0)) / phys.control_interval,
                    max_rate=jnp.maximum(jnp.max(rate_b), jnp.max(rate_c)),
                    distance=jnp.concatenate([d_b, d_c]))
    return state.replace(steps=state.steps + 1), info
