"""The control step against references: two-body orbits, impulse, torque,
fuel, attitude hold and the absence of spurious spin."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from spacemod_mjx._mjx import mjx

from spacemod_mjx import attitude, genome_json as J, mjcf, orbit, physics, rollout, scenario
from spacemod_mjx.config import MorphologyConfig, PhysicsConfig

from conftest import GENOMES

# The reference checks below are in inertial axes; the LVLH guidance frame has its own tests.
PHYS = PhysicsConfig(guidance_frame="inertial")
LVLH = PhysicsConfig()
ORBIT_STEPS = 58            # 5,800 s: one period at R is 5,794 s
LEVER = {"format": J.FORMAT, "name": "lever", "modules": [
    {"type": "control"}, {"type": "auxiliary", "parent": 0, "face": "-x"},
    {"type": "energy", "parent": 0, "face": "+y"}, {"type": "propulsion", "parent": 2, "face": "+x"}]}


@functools.lru_cache(maxsize=None)
def bodies():
    """fig1 (lopsided), cross (f_s = 1, thrust through the centre), lever (one off-centre thruster)."""
    gs = [J.load(GENOMES / "paper_fig1.json"), J.load(GENOMES / "symmetric_cross.json"), J.from_json(LEVER)]
    model, in_axes = mjcf.batch_models(gs, MorphologyConfig(), PHYS)
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack([jnp.asarray(v) for v in x]), *gs)
    body = jax.vmap(physics.body_from_genome)(stacked)
    data = mjx.make_data(mjcf.model_slice(model, in_axes, 0))
    return model, in_axes, body, data


@functools.lru_cache(maxsize=None)
def runner(phys: PhysicsConfig, n: int):
    """jit(vmap(rollout)) of an open-loop demand sequence [n, 3] per body."""
    model, in_axes, body, data = bodies()

    def run(key, m, b, demands):
        state = scenario.initial_state(key, m, phys)
        policy = lambda k, s: demands[jnp.minimum(s.steps, n - 1)]
        return state, rollout.rollout(key, b, phys, False, state, policy, n)[1]

    return jax.jit(jax.vmap(run, in_axes=(0, in_axes, 0, 0)))


def run(phys, demands, seed=0):
    model, in_axes, body, _ = bodies()
    demands = jnp.broadcast_to(jnp.asarray(demands, jnp.float32), (3,) + np.shape(demands)[-2:])
    keys = jax.random.split(jax.random.PRNGKey(seed), 3)
    return runner(phys, demands.shape[1])(keys, model, body, demands)


def one_orbit_error(phys) -> float:
    """m: the worst position error of pursuer and evader of the three bodies
    after one orbit with zero thrust, against float64 two-body propagation."""
    start, rec = run(phys, np.zeros((ORBIT_STEPS, 3)), seed=7)
    worst, t_end = 0.0, ORBIT_STEPS * phys.control_interval
    for i in range(3):
        ref = jax.tree_util.tree_map(lambda x: x[i], start.ref)
        for who in ("pursuer", "evader"):
            states = getattr(rec, who)
            pick = lambda k: jax.tree_util.tree_map(lambda x: x[i, k], states)
            r0, v0 = orbit.to_eci(ref, 0.0, pick(0))
            r1, _ = orbit.to_eci(ref, t_end, pick(ORBIT_STEPS))
            want = orbit.two_body_reference(r0, v0, np.array([0.0, t_end]))[0][-1]
            worst = max(worst, float(np.linalg.norm(r1 - want)))
    return worst


def test_one_orbit_matches_float64_two_body():
    worst = one_orbit_error(PHYS)
    assert worst < 1.0, f"{worst:.3f} m after one orbit"


def test_no_spurious_spin_without_control():
    phys = dataclasses.replace(PHYS, attitude_control=False)
    _, rec = run(phys, np.zeros((ORBIT_STEPS, 3)))
    assert float(jnp.max(jnp.abs(rec.w))) < 1e-6
    # Full burns of the cross's centred thrusters make no torque either.
    _, rec = run(phys, np.tile([1.0, 1.0, 0.0], (ORBIT_STEPS, 1)))
    assert float(jnp.max(jnp.linalg.norm(rec.w[1], axis=-1))) < 1e-6


def test_one_burn_gives_the_analytic_delta_v():
    phys = dataclasses.replace(PHYS, gravity=False)
    _, rec = run(phys, np.array([[1.0, 0.0, 0.0]]))
    model, in_axes, body, _ = bodies()
    dv = np.asarray(rec.pursuer.v[1, 1] - rec.pursuer.v[1, 0])
    want = 50.0 * PHYS.burn_time / float(body.mass[1])
    assert dv[0] == pytest.approx(want, rel=1e-4)
    assert abs(dv[1]) < 1e-4 * want and abs(dv[2]) < 1e-4 * want


def test_fuel_is_exact_and_capped():
    _, rec = run(PHYS, np.tile([1.0, 1.0, 0.0], (8, 1)))
    _, _, body, _ = bodies()
    budget = float(body.impulse_budget[1])
    assert budget == pytest.approx(4 * 260 * orbit.G0 * 0.47, rel=1e-6)
    per_step = 2 * 50.0 * PHYS.burn_time            # two thrusters at full throttle
    impulse = np.asarray(rec.impulse[1])
    want = np.minimum(per_step * np.arange(9), budget)
    assert np.allclose(impulse, want, rtol=1e-5)
    assert (np.asarray(rec.impulse) <= np.asarray(body.impulse_budget)[:, None] * (1 + 1e-6)).all()
    # In kg, as simulate reports it: impulse / (I_sp g0).
    assert impulse[-1] / (260 * orbit.G0) == pytest.approx(4 * 0.47, rel=1e-5)


def test_off_centre_thrust_gives_the_analytic_torque():
    # Lever: a thruster at (1.5h, h, 0) exhausting +x, centre of mass at
    # (0, h/2, 0). The torque is fixed in body axes, so whatever the throttle
    # did during the burn, the angular momentum it leaves is (r x push) times
    # the impulse spent. Wheels and interlock off, so nothing else acts.
    from spacemod_mjx import morphology as M
    # A 1 s burn keeps the spin (~2 rad/s) inside the integrator's accurate range.
    phys = dataclasses.replace(PHYS, attitude_control=False, gravity=False, thrust_inhibit_angle=10.0,
                               burn_time=1.0, burn_substeps=10)
    _, rec = run(phys, np.array([[-1.0, 0.0, 0.0]]))
    g = J.from_json(LEVER)
    mp, th = M.mass_properties(g), M.thrusters(g)
    r = np.asarray(th.pos[3]) - np.asarray(mp.com)
    per_newton_second = np.cross(r, -np.asarray(th.exhaust[3]))
    assert np.allclose(per_newton_second, [0, 0, 0.5 * MorphologyConfig().module_edge], atol=1e-6)
    impulse = float(rec.impulse[2, 1])
    assert impulse > 40.0
    momentum = np.asarray(mp.inertia) @ np.asarray(rec.w[2, 1])
    assert np.allclose(momentum, per_newton_second * impulse, rtol=1e-4, atol=1e-3)


def test_wrench_matrix_is_what_mjx_computes_at_any_attitude():
    """The step applies ``actuator_wrench`` (one MJX call per episode) instead
    of an MJX forward pass per burn substep: at random attitudes, rates and
    inputs, including wheel torques at saturation, it gives the same force
    and torque as MJX itself, to float32 round-off (on a GPU too: before the
    matrix ran at full precision, TF32 put its torques 2e-3 off there)."""
    model, in_axes, body, data = bodies()
    rng = np.random.default_rng(11)
    n = model.actuator_ctrlrange.shape[-2]
    quats = rng.normal(size=(3, 5, 4))
    quats /= np.linalg.norm(quats, axis=-1, keepdims=True)
    rates = rng.normal(scale=0.5, size=(3, 5, 3))
    ctrl = np.concatenate([rng.uniform(0, 1, (3, 5, n - 3)), rng.uniform(-1, 1, (3, 5, 3))], -1)

    def both(m, q, w, u):
        top = m.actuator_ctrlrange[:, 1]
        u = jnp.concatenate([u[:-3], u[-3:] * top[-3:]])   # wheels up to +-wheel_torque
        d = data.replace(qpos=data.qpos.at[:7].set(jnp.concatenate([jnp.zeros(3), q])),
                         qvel=data.qvel.at[:6].set(jnp.concatenate([jnp.zeros(3), w])), ctrl=u)
        with jax.default_matmul_precision("highest"):    # the reference: no TF32 on a GPU
            direct = mjx.forward(m, d).qfrc_actuator[:6]
        wrench = attitude.mv(physics.actuator_wrench(m), u)
        return direct, jnp.concatenate([attitude.mv(attitude.quat_to_mat(q), wrench[:3]), wrench[3:]])

    per_body = jax.vmap(jax.vmap(both, in_axes=(None, 0, 0, 0)), in_axes=(in_axes, 0, 0, 0))
    direct, ours = map(np.asarray, jax.jit(per_body)(model, jnp.asarray(quats, jnp.float32),
                                                     jnp.asarray(rates, jnp.float32), jnp.asarray(ctrl, jnp.float32)))
    assert np.abs(direct).max() > 10.0     # thrusters fire: tens of newtons
    np.testing.assert_allclose(ours, direct, atol=2e-5 * np.abs(direct).max())


def test_attitude_hold_symmetric_vs_lopsided():
    # Full burns for 5 intervals, wheels on.
    err = lambda rec, i: max(float(np.linalg.norm(np.asarray(attitude.attitude_error(q, scenario.IDENTITY))))
                             for q in rec.q[i])
    _, rec = run(PHYS, np.tile([1.0, 1.0, 0.0], (5, 1)))
    assert err(rec, 1) < 1e-4 and float(rec.max_rate[1].max()) < 1e-4      # cross: centred thrust, held
    full = 2 * 50.0 * PHYS.burn_time
    assert float(rec.impulse[1, 1]) == pytest.approx(full, rel=1e-5)
    # The lever's thruster makes 7.5 N m against 1 N m of wheel torque: the
    # wheels saturate, the body turns until the interlock cuts the thrust,
    # and only part of the burn is delivered.
    _, rec = run(PHYS, np.tile([-1.0, 0.0, 0.0], (5, 1)))
    assert float(rec.max_rate[2].max()) > 0.3
    assert float(rec.impulse[2, 1]) < 0.5 * 50.0 * PHYS.burn_time


def test_random_actions_stay_finite():
    demands = np.asarray(jax.random.uniform(jax.random.PRNGKey(1), (ORBIT_STEPS, 3), minval=-1, maxval=1))
    _, rec = run(PHYS, demands)
    for leaf in jax.tree_util.tree_leaves(rec):
        assert np.isfinite(np.asarray(leaf)).all()


def test_lvlh_demand_pushes_along_the_local_axes():
    # Gravity off: a full radial demand gives the analytic delta-v along the
    # reference point's radial direction at the burn (it turns 0.01 rad in 10 s).
    phys = dataclasses.replace(LVLH, gravity=False)
    start, rec = run(phys, np.array([[1.0, 0.0, 0.0]]))
    _, _, body, _ = bodies()
    ref = jax.tree_util.tree_map(lambda x: x[1], start.ref)
    dv = np.asarray(rec.pursuer.v[1, 1] - rec.pursuer.v[1, 0])
    frame = np.asarray(orbit.lvlh(ref, 0.5 * PHYS.burn_time))
    want = 50.0 * PHYS.burn_time / float(body.mass[1])
    # Within 1e-3 rad: the wheels track the turning frame with a small lag.
    assert np.allclose(frame @ dv, [want, 0.0, 0.0], atol=1e-3 * want)


def lvlh_orbit_of_burns(phys):
    """The cross turning with the local frame for one orbit, firing every
    interval: (rec, its largest attitude error against the LVLH target)."""
    start, rec = run(phys, np.tile([1.0, 1.0, 0.0], (ORBIT_STEPS, 1)))
    i = 1
    state = jax.tree_util.tree_map(lambda x: x[i], start)
    worst = 0.0
    for k in range(ORBIT_STEPS + 1):
        q_t, _ = physics.attitude_target(state, k * phys.control_interval, phys)
        worst = max(worst, float(np.linalg.norm(np.asarray(attitude.attitude_error(rec.q[i, k], q_t)))))
    return rec, worst


def test_lvlh_attitude_is_held_through_an_orbit_of_burns():
    rec, worst = lvlh_orbit_of_burns(LVLH)
    i = 1
    print(f"largest LVLH attitude error over the orbit: {worst:.2e} rad")
    assert worst < 1e-3, worst
    # Until the tank ran dry the burns were delivered in full (no interlock cuts).
    budget = float(bodies()[2].impulse_budget[i])
    full = 2 * 50.0 * PHYS.burn_time
    assert float(rec.impulse[i, 4]) == pytest.approx(min(4 * full, budget), rel=1e-5)


def test_wheel_law_in_every_rotation_step_frees_the_substeps():
    # Sampled once per substep, the PD law loses the turning LVLH attitude
    # with 10 s coast substeps (bandwidth x step = 5; scripts/substep_accuracy.py).
    # Evaluated in every step of the rotation integrator it holds it, with 14
    # substeps per control step instead of 65.
    few = dict(burn_substeps=5, coast_substeps=9)
    _, lost = lvlh_orbit_of_burns(dataclasses.replace(LVLH, **few))
    rec, held = lvlh_orbit_of_burns(dataclasses.replace(LVLH, **few, wheel_law_step="rotation"))
    assert lost > 0.5 and held < 1e-3, (lost, held)
    budget = float(bodies()[2].impulse_budget[1])
    assert float(rec.impulse[1, 4]) == pytest.approx(min(4 * 2 * 50.0 * PHYS.burn_time, budget), rel=1e-5)


def test_a_longer_coast_rotation_step_keeps_held_attitudes():
    # While the wheels hold the attitude the rates stay near the LVLH rate
    # (1e-3 rad/s), where a 2 s step (one per coast substep instead of eight)
    # changes the attitude by far less than the hold's own error.
    coarse = dataclasses.replace(LVLH, coast_rotation_dt=2.0)
    rec, worst = lvlh_orbit_of_burns(coarse)
    fine, _ = lvlh_orbit_of_burns(LVLH)
    assert worst < 1e-3, worst
    gap = lambda a, b: max(float(np.linalg.norm(np.asarray(attitude.attitude_error(x, y))))
                           for x, y in zip(a, b))
    # Under these burns the cross is held; fig1's and the lever's thrust
    # saturate their wheels, and how a tumble goes on depends on any change of step.
    assert gap(rec.q[1], fine.q[1]) < 1e-4
    assert np.allclose(rec.impulse[1], fine.impulse[1], rtol=1e-5)
    # With no thrust the wheels turn all three with the local frame, the two
    # lopsided bodies too (the same two programs, other demands).
    coast = np.zeros((ORBIT_STEPS, 3))
    coarse_q, fine_q = run(coarse, coast)[1].q, run(LVLH, coast)[1].q
    for i in range(3):
        assert gap(coarse_q[i], fine_q[i]) < 1e-4, i
