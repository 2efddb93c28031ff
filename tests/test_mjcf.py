"""mjcf.py: the standalone MJCF, the padded template and the population batch.

MuJoCo C (float64) is the reference for the physics; MJX (float32) runs one
jit of one vmap over 16 padded models, compiled once per session.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from spacemod_mjx._mjx import mjx

from conftest import POP, member, random_population
from spacemod_mjx import genome as G
from spacemod_mjx import genome_json as J
from spacemod_mjx import mjcf
from spacemod_mjx import morphology as Mo
from spacemod_mjx.config import MorphologyConfig, PhysicsConfig

MORPH = MorphologyConfig()
PHYS = PhysicsConfig()
M = 16          # template slots (GenomeConfig().max_modules)
DT = 0.05       # s; short steps keep the 10-step rollouts smooth
STEPS = 10


# -------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def fig1(fig1_path):
    return J.load(fig1_path)


@pytest.fixture(scope="module")
def fig1_model(fig1):
    return mujoco.MjModel.from_xml_string(mjcf.standalone_xml(fig1, name="paper-fig1"))


@pytest.fixture(scope="module")
def population(fig1):
    """16 genomes: Fig. 1 in slot 0, then 15 random valid ones (2..16 modules)."""
    pop, ok, _ = random_population(3)
    assert bool(np.all(ok))
    return [G.to_numpy(fig1)] + [G.to_numpy(member(pop, i)) for i in range(1, POP)]


@pytest.fixture(scope="module")
def batch(population):
    return mjcf.batch_models(population, MORPH, PHYS, max_modules=M, timestep=DT)


def body_inertia_full(m: mujoco.MjModel, body: int) -> np.ndarray:
    """Inertia about the COM in body axes from MuJoCo's principal form: [3, 3]."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, m.body_iquat[body])
    R = R.reshape(3, 3)
    return R @ np.diag(m.body_inertia[body]) @ R.T


def rotational_mass_block(m: mujoco.MjModel, quat=(1, 0, 0, 0)) -> np.ndarray:
    """The robot free joint's rotational 3x3 block of the joint-space mass matrix."""
    d = mujoco.MjData(m)
    d.qpos[mjcf.ROBOT_QPOS][3:] = quat
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    try:
        mujoco.mj_fullM(m, d, full)  # mujoco >= 4
    except TypeError:
        mujoco.mj_fullM(m, full, d.qM)  # mujoco 3.x
    return full[3:6, 3:6]


def name(m, obj, i):
    return mujoco.mj_id2name(m, obj, i)


def random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


# -------------------------------------------------------------- the body


def test_assembly_matches_morphology(population):
    """The float64 assembly equals morphology.py's float32 mass properties and thrusters."""
    stacked = jax.tree_util.tree_map(lambda *x: np.stack(x), *population)
    mp = jax.jit(jax.vmap(lambda g: Mo.mass_properties(g, MORPH)))(stacked)
    th = jax.jit(jax.vmap(lambda g: Mo.thrusters(g, MORPH)))(stacked)
    for k, g in enumerate(population):
        a = mjcf.assembly(g, MORPH)
        n = a.n
        np.testing.assert_allclose(a.mass, mp.mass[k], rtol=1e-6)
        np.testing.assert_allclose(a.com, mp.com[k], atol=1e-6)
        np.testing.assert_allclose(a.inertia, mp.inertia[k], rtol=1e-5, atol=1e-5)
        np.testing.assert_array_equal(a.thruster, np.asarray(th.mask[k][:n]))
        np.testing.assert_allclose(a.nozzle, th.pos[k][:n], atol=1e-6)
        np.testing.assert_allclose(a.exhaust, th.exhaust[k][:n], atol=0)


def test_quat_z_to():
    rng = np.random.default_rng(0)
    vs = list(G.FACE_DIRS.astype(float)) + [v / np.linalg.norm(v) for v in rng.normal(size=(5, 3))]
    for v in vs:
        q = mjcf.quat_z_to(v)
        z = np.zeros(3)
        mujoco.mju_rotVecQuat(z, np.array([0.0, 0.0, 1.0]), q)
        np.testing.assert_allclose(z, v, atol=1e-12)
        assert abs(np.linalg.norm(q) - 1) < 1e-12


def test_standalone_xml_loads_with_names_and_options(fig1, fig1_model, tmp_path):
    xml = mjcf.standalone_xml(fig1, name="paper-fig1")
    path = tmp_path / "robot.xml"
    path.write_text(xml)
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.nbody == 3 and m.ngeom == 12 and m.nsite == 3 and m.nu == 6 and m.njnt == 2
    assert 'diaginertia=' in xml and 'integrator="Euler"' in xml and "<freejoint" in xml

    geom_names = [name(m, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(m.ngeom)]
    types = [G.MODULE_TYPES[t] for t in fig1.types[:11]]
    assert geom_names == [f"module_{i}_{t}" for i, t in enumerate(types)] + ["evader"]
    assert [name(m, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(m.nsite)] == \
        ["thruster_6", "thruster_7", "thruster_10"]
    assert [name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)] == \
        ["thrust_6", "thrust_7", "thrust_10", "wheel_x", "wheel_y", "wheel_z"]
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "evader") == mjcf.EVADER_BODY

    assert np.all(m.opt.gravity == 0) and m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert m.opt.timestep == PHYS.burn_time / PHYS.burn_substeps
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    # Paper colours: control blue, auxiliary green, energy yellow, propulsion red, connector grey.
    for i, t in enumerate(fig1.types[:11]):
        np.testing.assert_allclose(m.geom_rgba[i], mjcf.RGBA[int(t)])
    r, g_, b, _ = m.geom_rgba[0]
    assert b > max(r, g_)  # control module is blue
    np.testing.assert_allclose(m.geom_size[:11], MORPH.module_edge / 2)

    # The evader: a solid sphere of the configured mass and radius.
    e = mjcf.EVADER_BODY
    assert m.body_mass[e] == PHYS.evader_mass
    np.testing.assert_allclose(m.body_inertia[e], 0.4 * PHYS.evader_mass * PHYS.evader_radius ** 2)
    assert m.geom_size[11, 0] == PHYS.evader_radius


def test_standalone_mass_properties(fig1, fig1_model):
    """110 kg, body origin at the COM, inertia about the COM as morphology.py says."""
    m = fig1_model
    mp = Mo.mass_properties(fig1, MORPH)
    assert m.body_mass[mjcf.ROBOT_BODY] == 110.0
    np.testing.assert_allclose(m.body_ipos[mjcf.ROBOT_BODY], 0, atol=1e-15)
    np.testing.assert_allclose(m.body_quat[mjcf.ROBOT_BODY], [1, 0, 0, 0])  # genome axes
    np.testing.assert_allclose(body_inertia_full(m, mjcf.ROBOT_BODY), mp.inertia, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(rotational_mass_block(m), mp.inertia, rtol=1e-6, atol=1e-6)
    assert abs(mp.inertia[0, 1]) > 1  # the test body does have products of inertia
    # Geoms sit at cell * edge - com.
    a = mjcf.assembly(fig1, MORPH)
    np.testing.assert_allclose(m.geom_pos[:11], a.centre - np.asarray(mp.com), atol=1e-6)


def test_thruster_force_and_torque(fig1, fig1_model):
    """ctrl = 1: qacc linear = -exhaust T / m, angular = I^-1 (r x F), r from the COM."""
    m = fig1_model
    lay = mjcf.layout(m)
    a = mjcf.assembly(fig1, MORPH)
    inv_i = np.linalg.inv(a.inertia)
    d = mujoco.MjData(m)
    quat = random_quat(np.random.default_rng(5))
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    rot = rot.reshape(3, 3)
    for i in np.flatnonzero(a.thruster):
        d.ctrl[:] = 0
        d.ctrl[lay.thrust[i]] = 1.0
        mujoco.mj_forward(m, d)
        force = -a.exhaust[i] * MORPH.thrust
        r = a.nozzle[i] - a.com
        np.testing.assert_allclose(d.qacc[0:3], force / a.mass, atol=1e-12)
        np.testing.assert_allclose(d.qacc[3:6], inv_i @ np.cross(r, force), atol=1e-10)
        np.testing.assert_allclose(d.qacc[mjcf.EVADER_QVEL], 0)
        assert d.actuator_force[lay.thrust[i]] == pytest.approx(MORPH.thrust)
        # ctrllimited: a demand of 3 is clamped to full thrust.
        d.ctrl[lay.thrust[i]] = 3.0
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.qacc[0:3], force / a.mass, atol=1e-12)
        # Rotated body: the force turns with it (world linear qacc = R F / m),
        # the body-frame angular qacc does not change.
        d.qpos[mjcf.ROBOT_QPOS][3:] = quat
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.qacc[0:3], rot @ force / a.mass, atol=1e-12)
        np.testing.assert_allclose(d.qacc[3:6], inv_i @ np.cross(r, force), atol=1e-10)
        d.qpos[mjcf.ROBOT_QPOS][3:] = [1, 0, 0, 0]


def test_wheels_torque_about_body_axes(fig1, fig1_model):
    """Wheel ctrl tau on axis k gives body-frame qacc I^-1 tau e_k at any attitude."""
    m = fig1_model
    lay = mjcf.layout(m)
    a = mjcf.assembly(fig1, MORPH)
    inv_i = np.linalg.inv(a.inertia)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    for quat in ([1, 0, 0, 0], random_quat(rng)):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, np.asarray(quat, float))
        rot = rot.reshape(3, 3)
        for k in range(3):
            d.qpos[mjcf.ROBOT_QPOS] = [0, 0, 0, *quat]
            d.qvel[:] = 0
            d.ctrl[:] = 0
            d.ctrl[lay.wheel[k]] = 0.1
            mujoco.mj_forward(m, d)
            tau = 0.1 * np.eye(3)[k]
            np.testing.assert_allclose(d.qacc[0:3], 0, atol=1e-14)
            np.testing.assert_allclose(d.qacc[3:6], inv_i @ tau, atol=1e-12)
            # In the world: the torque R tau on the world inertia R I R^T.
            alpha_world = np.linalg.solve(rot @ a.inertia @ rot.T, rot @ tau)
            np.testing.assert_allclose(rot @ d.qacc[3:6], alpha_world, atol=1e-12)
            # Saturation at phys.wheel_torque.
            d.ctrl[lay.wheel[k]] = -5.0
            mujoco.mj_forward(m, d)
            np.testing.assert_allclose(d.qacc[3:6], inv_i @ (-PHYS.wheel_torque * np.eye(3)[k]), atol=1e-12)


def test_free_joint_angular_velocity_is_body_frame(fig1_model):
    m = fig1_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(2)
    quat = random_quat(rng)
    omega = np.array([0.3, -0.2, 0.5])
    d.qpos[mjcf.ROBOT_QPOS] = [0, 0, 0, *quat]
    d.qvel[mjcf.ROBOT_QVEL] = [0, 0, 0, *omega]
    mujoco.mj_forward(m, d)
    local, world = np.zeros(6), np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, mjcf.ROBOT_BODY, local, 1)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, mjcf.ROBOT_BODY, world, 0)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    np.testing.assert_allclose(local[:3], omega, atol=1e-12)
    np.testing.assert_allclose(world[:3], rot.reshape(3, 3) @ omega, atol=1e-12)


def test_wheels_off(fig1):
    for phys in (PhysicsConfig(wheel_torque=0.0), PhysicsConfig(attitude_control=False)):
        m = mujoco.MjModel.from_xml_string(mjcf.standalone_xml(fig1, MORPH, phys))
        lay = mjcf.layout(m)
        np.testing.assert_array_equal(m.actuator_gear[lay.wheel], 0)


# -------------------------------------------------------------- the template


def test_layout_constants(fig1, fig1_model):
    pm = mjcf.padded_model(fig1, M)
    lay = mjcf.layout(pm)
    np.testing.assert_array_equal(lay.thrust, mjcf.thrust_ids(M))
    np.testing.assert_array_equal(lay.wheel, mjcf.wheel_ids(M))
    assert pm.nu == M + mjcf.N_WHEELS and pm.nq == 14 and pm.nv == 12
    s = mjcf.layout(fig1_model)
    assert list(np.flatnonzero(s.thrust >= 0)) == [6, 7, 10]
    for model in (pm, fig1_model):
        for j, adr in ((mjcf.ROBOT_JOINT, (0, 0)), (mjcf.EVADER_JOINT, (7, 6))):
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            assert model.jnt_type[jid] == mujoco.mjtJoint.mjJNT_FREE
            assert (model.jnt_qposadr[jid], model.jnt_dofadr[jid]) == adr


def test_padded_template_structure(fig1, fig1_model):
    pm = mjcf.padded_model(fig1, M)
    assert pm.ngeom == M + 1 and pm.nsite == M and pm.nu == M + 3
    assert [name(pm, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(M)] == [f"module_{i}" for i in range(M)]
    assert [name(pm, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(pm.nu)] == \
        [f"thrust_{i}" for i in range(M)] + list(mjcf.WHEELS)
    # Unused slots: invisible, at the COM; non-thrusters: gear 0.
    np.testing.assert_array_equal(pm.geom_rgba[11:M, 3], 0)
    np.testing.assert_array_equal(pm.geom_pos[11:M], 0)
    np.testing.assert_array_equal(pm.geom_rgba[:11], fig1_model.geom_rgba[:11])
    np.testing.assert_array_equal(pm.geom_pos[:11], fig1_model.geom_pos[:11])
    live = [6, 7, 10]
    dead = [s for s in range(M) if s not in live]
    np.testing.assert_array_equal(pm.actuator_gear[dead], 0)
    np.testing.assert_array_equal(pm.actuator_gear[live], fig1_model.actuator_gear[:3])
    np.testing.assert_array_equal(pm.site_pos[live], fig1_model.site_pos)
    # Same compiled mass properties as the standalone model, to the bit.
    for field in ("body_mass", "body_inertia", "body_iquat", "body_ipos", "body_subtreemass"):
        np.testing.assert_array_equal(getattr(pm, field), getattr(fig1_model, field), err_msg=field)
    with pytest.raises(ValueError, match="more than the template's 8 slots"):
        mjcf.padded_model(fig1, 8)


def _c_rollout(m: mujoco.MjModel, qpos, qvel, ctrls):
    """MuJoCo C: qacc after mj_forward with ctrls[0], then qpos/qvel after each mj_step."""
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = qpos, qvel
    d.ctrl[:] = ctrls[0]
    mujoco.mj_forward(m, d)
    qacc = d.qacc.copy()
    qs, vs = [], []
    for c in ctrls:
        d.ctrl[:] = c
        mujoco.mj_step(m, d)
        qs.append(d.qpos.copy())
        vs.append(d.qvel.copy())
    return qacc, np.array(qs), np.array(vs)


def _mjx_rollout(m: mjx.Model, qpos, qvel, ctrls):
    """MJX: qacc after forward with ctrls[0], then qpos/qvel after each step."""
    d = mjx.make_data(m).replace(qpos=qpos, qvel=qvel)
    qacc = mjx.forward(m, d.replace(ctrl=ctrls[0])).qacc

    def step(d, c):
        d = mjx.step(m, d.replace(ctrl=c))
        return d, (d.qpos, d.qvel)

    _, (qs, vs) = jax.lax.scan(step, d, ctrls)
    return qacc, qs, vs


def _initial_state(rng):
    """A tumbling robot away from identity and a moving evader: qpos [14], qvel [12]."""
    qpos = np.concatenate([rng.normal(scale=0.1, size=3), random_quat(rng),
                           [3.0, 0.5, -0.2], random_quat(rng)])
    qvel = np.concatenate([rng.normal(scale=0.1, size=3), rng.normal(scale=0.3, size=3),
                           rng.normal(scale=0.1, size=3), rng.normal(scale=0.3, size=3)])
    return qpos, qvel


def test_template_slot_equals_standalone(population, batch):
    """16 templates in one vmapped MJX rollout match each standalone model.

    Every slot gets thrust demands, also the slots without a thruster (their
    gear is 0), and wheel demands beyond saturation. The standalone models run
    in MuJoCo C (float64), with ctrl mapped by actuator name; MJX's float32
    must agree to round-off. Fig. 1 (slot 0) also runs standalone in MJX.
    """
    batched, in_axes = batch
    rng = np.random.default_rng(4)
    states = [_initial_state(rng) for _ in population]
    qpos = np.array([s[0] for s in states])
    qvel = np.array([s[1] for s in states])
    ctrls = np.concatenate([rng.uniform(0, 1, size=(POP, STEPS, M)),
                            rng.uniform(-0.4, 0.4, size=(POP, STEPS, 3))], axis=-1)
    # One jit of one vmap over the population (no nested vmap: DESIGN.md).
    rollout = jax.jit(jax.vmap(_mjx_rollout, in_axes=(in_axes, 0, 0, 0)))
    qacc, qs, vs = jax.device_get(rollout(
        batched, jnp.asarray(qpos, jnp.float32), jnp.asarray(qvel, jnp.float32),
        jnp.asarray(ctrls, jnp.float32)))

    for k, g in enumerate(population):
        sm = mujoco.MjModel.from_xml_string(mjcf.standalone_xml(g, MORPH, PHYS, timestep=DT))
        lay = mjcf.layout(sm)
        s_ctrl = np.zeros((STEPS, sm.nu))
        has = lay.thrust >= 0
        s_ctrl[:, lay.thrust[has]] = ctrls[k][:, :M][:, np.flatnonzero(has)]
        s_ctrl[:, lay.wheel] = ctrls[k][:, M:]
        ref_qacc, ref_qs, ref_vs = _c_rollout(sm, qpos[k], qvel[k], s_ctrl)
        assert np.abs(ref_qacc[:6]).max() > 1e-3  # the test does push the body
        # Measured: 6e-7 (qacc up to 1.6), 1.1e-6 (qpos up to 3 m), 9e-8 (qvel).
        np.testing.assert_allclose(qacc[k], ref_qacc, atol=5e-6, err_msg=f"qacc {k}")
        np.testing.assert_allclose(qs[k], ref_qs, atol=1e-5, err_msg=f"qpos {k}")
        np.testing.assert_allclose(vs[k], ref_vs, atol=2e-6, err_msg=f"qvel {k}")

        # The padded template in C gives the standalone's numbers to float64 round-off.
        pm = mjcf.padded_model(g, M, MORPH, PHYS, timestep=DT)
        pad_qacc, pad_qs, _ = _c_rollout(pm, qpos[k], qvel[k], ctrls[k])
        np.testing.assert_allclose(pad_qacc, ref_qacc, atol=1e-12)
        np.testing.assert_allclose(pad_qs, ref_qs, atol=1e-12)

    # Fig. 1 standalone in MJX (its own structure, its own jit) against slot 0.
    sm = mujoco.MjModel.from_xml_string(mjcf.standalone_xml(population[0], MORPH, PHYS, timestep=DT))
    lay = mjcf.layout(sm)
    s_ctrl = np.zeros((STEPS, sm.nu))
    s_ctrl[:, lay.thrust[lay.thrust >= 0]] = ctrls[0][:, [6, 7, 10]]
    s_ctrl[:, lay.wheel] = ctrls[0][:, M:]
    one = jax.jit(_mjx_rollout)(mjcf.put_model(sm), jnp.asarray(qpos[0], jnp.float32),
                                jnp.asarray(qvel[0], jnp.float32), jnp.asarray(s_ctrl, jnp.float32))
    one_qacc, one_qs, _ = jax.device_get(one)
    np.testing.assert_allclose(one_qacc, qacc[0], atol=1e-5, rtol=1e-5)
    np.testing.assert_allclose(one_qs, qs[0], atol=1e-5)


# -------------------------------------------------------------- batching


def _paths(tree):
    flat = jax.tree_util.tree_flatten_with_path(tree, is_leaf=lambda x: x is None)[0]
    return {jax.tree_util.keystr(p, simple=True, separator="."): v for p, v in flat}


def test_batch_axes_exactly_the_differing_leaves(population, batch):
    batched, in_axes = batch
    axes = _paths(in_axes)
    leaves = _paths(batched)
    singles = [_paths(mjcf.put_model(mjcf.padded_model(g, M, MORPH, PHYS, timestep=DT)))
               for g in population]
    for path, ax in axes.items():
        vals = [np.asarray(s[path]) for s in singles]
        differ = not all(np.array_equal(vals[0], v) for v in vals[1:])
        assert (ax == 0) == differ, path
        leaf = np.asarray(leaves[path])
        if ax == 0:
            assert leaf.shape == (POP,) + vals[0].shape, path
            np.testing.assert_array_equal(leaf, np.stack(vals), err_msg=path)
        else:
            assert ax is None
            np.testing.assert_array_equal(leaf, vals[0], err_msg=path)
    per_genome = {"geom_pos", "geom_rgba", "body_mass", "body_inertia", "body_iquat",
                  "body_subtreemass", "site_pos", "site_quat", "actuator_gear", "dof_invweight0"}
    assert per_genome <= {p for p, a in axes.items() if a == 0}
    shared = {"geom_size", "actuator_ctrlrange",
              "actuator_gainprm", "opt.timestep", "body_ipos"}
    assert all(axes[p] is None for p in shared)
    assert batched.opt.timestep == np.float32(DT)


def test_model_slice_and_inputs(population, batch):
    batched, in_axes = batch
    i = 5
    got = _paths(mjcf.model_slice(batched, in_axes, i))
    want = _paths(mjcf.put_model(mjcf.padded_model(population[i], M, MORPH, PHYS, timestep=DT)))
    assert got.keys() == want.keys()
    for path in want:
        np.testing.assert_array_equal(np.asarray(got[path]), np.asarray(want[path]), err_msg=path)

    # A batched Genome gives the same batch as a list of genomes; force batches equal leaves.
    four = population[:4]
    stacked = jax.tree_util.tree_map(lambda *x: np.stack(x), *four)
    b1, a1 = mjcf.batch_models(four, max_modules=M, timestep=DT)
    b2, a2 = mjcf.batch_models(stacked, max_modules=M, timestep=DT, force=["opt.timestep"])
    ax1, ax2 = _paths(a1), _paths(a2)
    assert ax1["opt.timestep"] is None and ax2["opt.timestep"] == 0
    assert {p for p in ax1 if ax1[p] != ax2[p]} == {"opt.timestep"}
    assert np.asarray(b2.opt.timestep).shape == (4,)
    np.testing.assert_array_equal(np.asarray(b1.geom_pos), np.asarray(b2.geom_pos))
    with pytest.raises(ValueError, match="no leaf"):
        mjcf.batch_models(four, max_modules=M, force=["body_nonsense"])


def test_a_genome_met_again_is_not_compiled_again(population, batch, monkeypatch):
    # A population with repeats, as evolution makes them: the kept models
    # give the batch that compiling every genome afresh gives, bit for bit.
    mixed = [population[i] for i in (5, 1, 5, 0, 1, 5)]
    fresh = mjcf.stack_models([mjcf.padded_model(g, M, MORPH, PHYS, timestep=DT) for g in mixed])
    monkeypatch.setattr(mjcf, "padded_model", lambda *a, **k: pytest.fail("compiled a kept genome"))
    kept = mjcf.batch_models(mixed, MORPH, PHYS, max_modules=M, timestep=DT)
    for tree_kept, tree_fresh in zip(kept, fresh):
        got, want = _paths(tree_kept), _paths(tree_fresh)
        assert got.keys() == want.keys()
        for path in want:
            np.testing.assert_array_equal(np.asarray(got[path]), np.asarray(want[path]), err_msg=path)
    # Other settings are other models.
    with pytest.raises(pytest.fail.Exception, match="kept genome"):
        mjcf.batch_models(mixed[:1], MORPH, PHYS, max_modules=M, timestep=DT / 2)


def test_templates_read_from_their_attributes_are_what_put_model_gives(population):
    # batch_models reads a template's arrays off the MjModel instead of going
    # through mjx.put_model. Every leaf must be readable so (else it falls
    # back to put_model, at four times the cost), and equal in dtype, shape
    # and value, with the same static fields.
    models = [mjcf.padded_model(g, M, MORPH, PHYS, timestep=DT) for g in population]
    reader = mjcf._Reader.learn(models[0], mjcf._put_host(models[0]))
    assert reader is not None
    derived = sorted(p for p, names in reader.static_attrs.items() if names is None)
    assert all(p.startswith(("_impl.", "opt._impl.")) for p in derived), derived
    for i, m in enumerate(models):
        assert mjcf._same_model(reader.read(m), mjcf._put_host(m)), i


def test_a_reader_that_disagrees_with_put_model_is_turned_off(population, monkeypatch):
    models = [mjcf.padded_model(g, M, MORPH, PHYS, timestep=DT) for g in population[:3]]
    reader = mjcf._Reader.learn(models[0], mjcf._put_host(models[0]))
    wrong = list(reader.leaf_attrs)
    wrong[reader.ref.paths.index("body_mass")] = ("body_subtreemass",)
    reader.leaf_attrs = tuple(wrong)
    structure = ("a structure of this test",)
    monkeypatch.setitem(mjcf._READERS, structure, reader)
    for m in models[1:]:
        assert mjcf._same_model(mjcf._read_model(m, structure), mjcf._put_host(m))
    assert not reader.trusted and reader.checked == 1


def test_mismatched_structure_is_a_clear_error(fig1, population):
    with pytest.raises(mjcf.ModelMismatchError, match="static field.*'ngeom'"):
        mjcf.stack_models([mjcf.padded_model(fig1, 12), mjcf.padded_model(fig1, 13)])
    # Compiled without normalising the compiler's shortcut hints, two genomes
    # differ in static metadata (a module or a padding geom at the COM).
    raw = [mujoco.MjModel.from_xml_string(mjcf.padded_xml(g, M)) for g in population]
    with pytest.raises(mjcf.ModelMismatchError, match="sameframe"):
        mjcf.stack_models(raw)
