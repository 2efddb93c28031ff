"""Genome -> MuJoCo model: the standalone MJCF, the padded template, and the
population batch of ``mjx.Model`` (DESIGN.md, "The robot body" and "Batching
different bodies").

One builder, :func:`_model_xml`, writes the MJCF for both uses:

* ``slots=None``: the **standalone** model of one body, no padding. Geoms are
  ``module_<i>_<type>``; only propulsion modules get a ``thruster_<i>`` site
  and a ``thrust_<i>`` actuator. This is what ``export`` writes.
* ``slots=M``: the **padded template**, with exactly M geoms ``module_<s>``,
  M sites ``thruster_<s>`` and M actuators ``thrust_<s>``, one per genome slot
  s. A slot without a module has an invisible geom at the centre of mass; a
  slot without a thruster has gear 0. Every genome with at most M modules then
  compiles to a model of one structure, so a population can be vmapped.

The XML is written by hand rather than by ``MjSpec.to_xml``: in mujoco 4.0.1
``to_xml`` prints 6 significant digits and rewrites ``fullinertia`` as a
rounded ``diaginertia`` + ``quat``, so the exported file would not compile to
the model that the template slot simulates. Floats here are written with
``repr`` (shortest round-trip form), and the padded model is compiled from the
very same text.

Model layout (both kinds; M = ``max_modules``; the standalone model has one
``thrust_<i>`` per propulsion module, in node order, instead of M):

=========  ===============================================================
bodies     0 world, 1 ``robot`` (:data:`ROBOT_BODY`), 2 ``evader`` (:data:`EVADER_BODY`)
joints     ``robot_free`` then ``evader_free``, both free joints
qpos       robot [0:7] (pos 3, quat 4), evader [7:14]   (:data:`ROBOT_QPOS`, :data:`EVADER_QPOS`)
qvel       robot [0:6] (linear world 3, angular BODY frame 3), evader [6:12]
actuators  ``thrust_0 .. thrust_{M-1}`` (ids 0..M-1, ctrl in [0, 1]), then
           ``wheel_x, wheel_y, wheel_z`` (ids M..M+2, ctrl in N m, body axes)
sites      ``thruster_<s>``, site id = slot (padded)
=========  ===============================================================

The robot body frame is the genome frame translated to the assembly's centre
of mass: its axes are the genome axes, so the wheel torques are about the
genome's x, y, z. The free joint's rotational dofs are in the body frame
(MuJoCo's convention; ``tests/test_mjcf.py`` checks it).
"""

from __future__ import annotations

import collections
import dataclasses
import xml.etree.ElementTree as ET
from typing import Sequence

import jax
import mujoco
import numpy as np
from spacemod_mjx._mjx import mjx

from spacemod_mjx import genome as G
from spacemod_mjx.config import MorphologyConfig, PhysicsConfig

# --------------------------------------------------------------------------
# Layout constants (see the module docstring). ``layout()`` checks them on a
# compiled model by name.

ROBOT_BODY = 1
EVADER_BODY = 2
ROBOT_QPOS = slice(0, 7)
ROBOT_QVEL = slice(0, 6)
EVADER_QPOS = slice(7, 14)
EVADER_QVEL = slice(6, 12)
WHEELS = ("wheel_x", "wheel_y", "wheel_z")
N_WHEELS = len(WHEELS)
ROBOT_JOINT = "robot_free"
EVADER_JOINT = "evader_free"

EVADER_DISPLAY_POS = (3.0, 0.0, 0.0)
"""Where the evader sits in qpos0, m. Display only: the environment sets both
bodies' states itself."""

RGBA = {
    G.CONTROL: (0.15, 0.35, 0.85, 1.0),     # blue
    G.AUXILIARY: (0.20, 0.70, 0.30, 1.0),   # green
    G.ENERGY: (0.95, 0.80, 0.15, 1.0),      # yellow
    G.PROPULSION: (0.85, 0.20, 0.15, 1.0),  # red
    G.CONNECTOR: (0.60, 0.60, 0.60, 1.0),   # grey
}
"""Module colours as in the paper's figures."""
EVADER_RGBA = (0.70, 0.30, 0.80, 1.0)
UNUSED_RGBA = (0.5, 0.5, 0.5, 0.0)  # alpha 0: a padding geom is never drawn

# Optimisation hints that MuJoCo's compiler derives from the numbers (a geom
# at the body origin, an inertia that happens to be diagonal, ...). mjx.Model
# keeps them as np.ndarray pytree *metadata*, so two genomes that differ in
# them could not be stacked, yet MJX's JAX implementation never reads them.
# The padded model sets them to the value that is always correct ("no
# shortcut"); see _normalise_static_hints.
_STATIC_HINTS = ("body_sameframe", "body_simple", "dof_simplenum",
                 "geom_sameframe", "site_sameframe")


def thrust_ids(max_modules: int) -> np.ndarray:
    """Actuator ids of ``thrust_0..thrust_{M-1}`` in a padded model: int [M]."""
    return np.arange(max_modules)


def wheel_ids(max_modules: int) -> np.ndarray:
    """Actuator ids of ``wheel_x, wheel_y, wheel_z`` in a padded model: int [3]."""
    return max_modules + np.arange(N_WHEELS)


# --------------------------------------------------------------------------
# The assembly in float64 numbers.


@dataclasses.dataclass(frozen=True)
class Assembly:
    """One body's geometry on the host, float64, genome frame, n live modules.

    types:   int [n]      module type of node i
    centre:  [n, 3] m     cube centres
    mass:    float kg
    com:     [3] m        centre of mass
    inertia: [3, 3] kg m^2 about the centre of mass, genome axes
    thruster:[n] bool     node i is a propulsion module
    nozzle:  [n, 3] m     centre of the nozzle face (0 where not a thruster)
    exhaust: [n, 3]       unit exhaust direction (0 where not a thruster)
    """

    types: np.ndarray
    centre: np.ndarray
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    thruster: np.ndarray
    nozzle: np.ndarray
    exhaust: np.ndarray

    @property
    def n(self) -> int:
        return len(self.types)


def assembly(g: G.Genome, morph: MorphologyConfig = MorphologyConfig()) -> Assembly:
    """Mass properties and thrusters of one host genome, in float64.

    The same formulas as ``morphology.mass_properties`` and
    ``morphology.thrusters`` (which run in float32 on the device); MuJoCo
    compiles in double, so the MJCF gets the exact numbers rather than float32
    ones (0.3 and not 0.30000001192092896). The tests check the two agree.
    """
    g = G.to_numpy(g)
    n = int(np.sum(g.live))
    if n < 1 or not np.all(g.live[:n]):
        raise ValueError("a genome's live slots must be a non-empty prefix (see genome.py)")
    cells = G.host_cells(g)[:n].astype(np.float64)
    types = np.asarray(g.types[:n])
    edge, k = float(morph.module_edge), float(morph.module_mass)
    centre = cells * edge
    com = centre.mean(axis=0)
    r = centre - com
    own = k * edge ** 2 / 6.0  # solid cube about its own centre
    inertia = n * own * np.eye(3) + k * (np.sum(r * r) * np.eye(3) - r.T @ r)
    thruster = types == G.PROPULSION
    face = np.clip(np.asarray(g.face[:n]), 0, 5)
    exhaust = np.where(thruster[:, None], G.FACE_DIRS[face], 0).astype(np.float64)
    nozzle = np.where(thruster[:, None], centre + 0.5 * edge * exhaust, 0.0)
    return Assembly(types=types, centre=centre, mass=n * k, com=com, inertia=inertia,
                    thruster=thruster, nozzle=nozzle, exhaust=exhaust)


def quat_z_to(v: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the shortest rotation taking +z to unit v: [4]."""
    v = np.asarray(v, np.float64)
    q = np.array([1.0 + v[2], -v[1], v[0], 0.0])  # (1 + z.v, z x v), half-way form
    norm = np.linalg.norm(q)
    if norm < 1e-9:  # v = -z: any half turn about an axis normal to z
        return np.array([0.0, 1.0, 0.0, 0.0])
    return q / norm


# --------------------------------------------------------------------------
# The MJCF builder.


def _num(x) -> str:
    """Shortest round-trip text of a float; integers without '.0', no '-0'."""
    s = repr(float(x) + 0.0)
    return s[:-2] if s.endswith(".0") else s


def _vec(v) -> str:
    return " ".join(_num(x) for x in np.ravel(v))


def _sub(parent: ET.Element, tag: str, **attrs) -> ET.Element:
    return ET.SubElement(parent, tag, {k: v for k, v in attrs.items() if v is not None})


def _inertial_frame(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments [3] and a quaternion [4] of their axes, never the identity.

    MuJoCo marks a body whose inertia axes coincide with its frame as
    "simple" and then stores a sparser mass matrix; that sparsity is static
    metadata in MJX, so one symmetric genome would not batch with the rest.
    A diagonal inertia is therefore written in a frame turned 90 degrees
    about z (the same tensor, moments x and y swapped).
    """
    moments, axes = np.linalg.eigh(np.asarray(inertia, np.float64))
    axes[:, 2] = np.cross(axes[:, 0], axes[:, 1])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, axes.flatten())
    if abs(abs(quat[0]) - 1.0) < 1e-9:
        axes = np.stack([axes[:, 1], -axes[:, 0], axes[:, 2]], axis=1)
        moments = moments[[1, 0, 2]]
        mujoco.mju_mat2Quat(quat, axes.flatten())
    return moments, quat


def _default_timestep(phys: PhysicsConfig) -> float:
    """The burn substep; the environment replaces ``opt.timestep`` per phase."""
    return phys.burn_time / phys.burn_substeps


def _thruster_slots(asm: Assembly, slots: int | None) -> list[int]:
    """Slots that carry a thruster site and actuator: every slot when padded."""
    return list(range(slots)) if slots is not None else [int(i) for i in np.flatnonzero(asm.thruster)]


def _fires(asm: Assembly, s: int) -> bool:
    """Slot s holds a propulsion module (padding slots never do)."""
    return s < asm.n and bool(asm.thruster[s])


def _robot(world: ET.Element, asm: Assembly, morph: MorphologyConfig, slots: int | None) -> None:
    """One rigid body whose origin is the centre of mass, axes the genome's."""
    half = 0.5 * morph.module_edge
    robot = _sub(world, "body", name="robot", pos="0 0 0")
    _sub(robot, "freejoint", name=ROBOT_JOINT)
    moments, quat = _inertial_frame(asm.inertia)
    _sub(robot, "inertial", pos="0 0 0", mass=_num(asm.mass), diaginertia=_vec(moments), quat=_vec(quat))
    for s in range(asm.n if slots is None else slots):
        used = s < asm.n
        label = f"module_{s}_{G.MODULE_TYPES[asm.types[s]]}" if slots is None else f"module_{s}"
        _sub(robot, "geom", name=label, type="box", size=_vec([half] * 3),
             pos=_vec(asm.centre[s] - asm.com) if used else "0 0 0",
             rgba=_vec(RGBA[int(asm.types[s])] if used else UNUSED_RGBA),
             contype="0", conaffinity="0")
    for s in _thruster_slots(asm, slots):
        fires = _fires(asm, s)
        _sub(robot, "site", name=f"thruster_{s}", size=_num(0.1 * half),
             pos=_vec(asm.nozzle[s] - asm.com) if fires else "0 0 0",
             quat=_vec(quat_z_to(asm.exhaust[s])) if fires else "1 0 0 0")


def _evader(world: ET.Element, phys: PhysicsConfig) -> None:
    """A solid sphere on its own free joint."""
    r, me = phys.evader_radius, phys.evader_mass
    evader = _sub(world, "body", name="evader", pos=_vec(EVADER_DISPLAY_POS))
    _sub(evader, "freejoint", name=EVADER_JOINT)
    _sub(evader, "inertial", pos="0 0 0", mass=_num(me), diaginertia=_vec([0.4 * me * r * r] * 3))
    _sub(evader, "geom", name="evader", type="sphere", size=_num(r), rgba=_vec(EVADER_RGBA),
         contype="0", conaffinity="0")


def _actuators(root: ET.Element, asm: Assembly, morph: MorphologyConfig, phys: PhysicsConfig,
               slots: int | None) -> None:
    """Thrusters first (slot order), then the three wheels."""
    act = _sub(root, "actuator")
    # Thrust pushes along the site's -z, opposite the exhaust; the gain makes
    # actuator_force read in newtons. A slot without a thruster has gear 0.
    for s in _thruster_slots(asm, slots):
        _sub(act, "general", name=f"thrust_{s}", site=f"thruster_{s}",
             gear="0 0 -1 0 0 0" if _fires(asm, s) else "0 0 0 0 0 0",
             gainprm=_num(morph.thrust), ctrllimited="true", ctrlrange="0 1")
    # Reaction wheels: torque on the free joint's rotational dofs, which are
    # in the body frame. MuJoCo rejects an empty ctrlrange, so wheels that are
    # switched off keep a unit range and gear 0.
    tau = phys.wheel_torque if phys.attitude_control else 0.0
    for a, wheel in enumerate(WHEELS):
        gear = np.zeros(6)
        gear[3 + a] = 1.0 if tau > 0 else 0.0
        _sub(act, "general", name=wheel, joint=ROBOT_JOINT, gear=_vec(gear),
             ctrllimited="true", ctrlrange=_vec([-tau, tau]) if tau > 0 else "-1 1")


def _model_xml(asm: Assembly, morph: MorphologyConfig, phys: PhysicsConfig,
               slots: int | None, name: str, timestep: float | None) -> str:
    """The MJCF text: standalone (``slots=None``) or padded to ``slots`` slots."""
    if slots is not None and asm.n > slots:
        raise ValueError(f"genome has {asm.n} modules, more than the template's {slots} slots")
    root = ET.Element("mujoco", model=name)
    # inertiafromgeom="false": only the explicit <inertial> counts, so padding
    # geoms never change the mass. alignfree="false": the body frame must stay
    # on the genome axes (the wheels act about them), not move to the
    # principal axes.
    _sub(root, "compiler", angle="radian", inertiafromgeom="false", alignfree="false")
    dt = _default_timestep(phys) if timestep is None else timestep
    option = _sub(root, "option", timestep=_num(dt), gravity="0 0 0", integrator="Euler")
    _sub(option, "flag", contact="disable")
    world = _sub(root, "worldbody")
    _robot(world, asm, morph, slots)
    _evader(world, phys)
    _actuators(root, asm, morph, phys, slots)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"


# --------------------------------------------------------------------------
# Public builders.


def standalone_xml(g: G.Genome, morph: MorphologyConfig = MorphologyConfig(),
                   phys: PhysicsConfig = PhysicsConfig(), name: str | None = None,
                   *, timestep: float | None = None) -> str:
    """MJCF text of one host genome's body and the evader, with no padding.

    ``timestep`` defaults to the burn substep ``burn_time / burn_substeps``.
    """
    return _model_xml(assembly(g, morph), morph, phys, None, name or "spacemod_robot", timestep)


def padded_xml(g: G.Genome, max_modules: int, morph: MorphologyConfig = MorphologyConfig(),
               phys: PhysicsConfig = PhysicsConfig(), *, timestep: float | None = None) -> str:
    """MJCF text of the padded template for one genome (``max_modules`` slots)."""
    return _model_xml(assembly(g, morph), morph, phys, int(max_modules),
                      f"spacemod_template_{int(max_modules)}", timestep)


def _normalise_static_hints(m: mujoco.MjModel) -> mujoco.MjModel:
    """Set the compiler's shortcut flags to "no shortcut" (0), in place.

    These flags only let MuJoCo C skip work: ``*_sameframe = NONE`` computes
    the frame in full, ``body_simple = 0`` / ``dof_simplenum = 0`` factor the
    mass matrix in full. Both are exact for any model. They depend on the
    numbers (a module that lies at the centre of mass, an inertia that
    happens to be diagonal), and mjx.Model keeps them as static metadata, so
    without this two genomes' templates could not share one structure.
    Nothing that depends on mass or geometry is touched.
    """
    for field in _STATIC_HINTS:
        getattr(m, field)[:] = 0
    return m


def padded_model(g: G.Genome, max_modules: int, morph: MorphologyConfig = MorphologyConfig(),
                 phys: PhysicsConfig = PhysicsConfig(), *,
                 timestep: float | None = None) -> mujoco.MjModel:
    """Compile one genome's padded template on the host.

    Every derived field (body_subtreemass, dof_invweight0, actuator_acc0, ...)
    comes from MuJoCo's compiler for this genome's own numbers; nothing is
    edited afterwards except the static shortcut hints (see
    :func:`_normalise_static_hints`).
    """
    xml = padded_xml(g, max_modules, morph, phys, timestep=timestep)
    return _normalise_static_hints(mujoco.MjModel.from_xml_string(xml))


# --------------------------------------------------------------------------
# Name lookups.


@dataclasses.dataclass(frozen=True)
class Layout:
    """Ids and addresses of one compiled model (standalone or padded).

    thrust:       int [S] actuator id of ``thrust_<s>`` per slot s, -1 where the
                  model has none (S = number of module geoms)
    wheel:        int [3] actuator ids of ``wheel_x, wheel_y, wheel_z``
    robot_body, evader_body: body ids
    robot_qpos, robot_qvel, evader_qpos, evader_qvel: slices
    """

    thrust: np.ndarray
    wheel: np.ndarray
    robot_body: int
    evader_body: int
    robot_qpos: slice
    robot_qvel: slice
    evader_qpos: slice
    evader_qvel: slice


def _id(m: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    return mujoco.mj_name2id(m, kind, name)


def layout(m: mujoco.MjModel) -> Layout:
    """Look the names up in ``m`` and check them against the module constants."""
    n_slots = sum(1 for i in range(m.ngeom) if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i)
                  .startswith("module_"))
    act = mujoco.mjtObj.mjOBJ_ACTUATOR
    thrust = np.array([_id(m, act, f"thrust_{s}") for s in range(n_slots)])
    wheel = np.array([_id(m, act, w) for w in WHEELS])
    robot, evader = (_id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in ("robot", "evader"))
    jr, je = (_id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in (ROBOT_JOINT, EVADER_JOINT))
    out = Layout(
        thrust=thrust, wheel=wheel, robot_body=robot, evader_body=evader,
        robot_qpos=slice(int(m.jnt_qposadr[jr]), int(m.jnt_qposadr[jr]) + 7),
        robot_qvel=slice(int(m.jnt_dofadr[jr]), int(m.jnt_dofadr[jr]) + 6),
        evader_qpos=slice(int(m.jnt_qposadr[je]), int(m.jnt_qposadr[je]) + 7),
        evader_qvel=slice(int(m.jnt_dofadr[je]), int(m.jnt_dofadr[je]) + 6))
    expected = (ROBOT_BODY, EVADER_BODY, ROBOT_QPOS, ROBOT_QVEL, EVADER_QPOS, EVADER_QVEL)
    got = (out.robot_body, out.evader_body, out.robot_qpos, out.robot_qvel,
           out.evader_qpos, out.evader_qvel)
    if got != expected or np.any(wheel < 0):
        raise ValueError(f"model layout {got}, wheels {wheel} differ from mjcf's constants {expected}")
    return out


# --------------------------------------------------------------------------
# Batching a population.


class ModelMismatchError(ValueError):
    """Models cannot be stacked: their static structure differs."""


def put_model(m: mujoco.MjModel, device: jax.Device | None = None) -> mjx.Model:
    """``mjx.put_model`` with the JAX implementation (MJX 3.17 also has 'warp'
    and 'cpp'; the default depends on the device and installed packages)."""
    return mjx.put_model(m, device=device, impl="jax")


def _static_items(obj, prefix: str = ""):
    """(path, value) of every pytree-metadata field of an mjx dataclass, recursively."""
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        path = prefix + f.name
        if dataclasses.is_dataclass(v):
            yield from _static_items(v, path + ".")
        elif not isinstance(v, jax.Array):
            yield path, v


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return bool(a == b)


@dataclasses.dataclass(frozen=True)
class _HostModel:
    """An mjx.Model taken apart on the host: its leaves as numpy arrays (a
    tenth of the memory of the JAX arrays they come from) and its static
    metadata, which every model of a batch must share."""
    treedef: object
    paths: tuple[str, ...]
    leaves: tuple[np.ndarray, ...]
    static: dict


_PATHS: dict = {}   # treedef -> its leaves' paths, which are the same for every model of a structure


def _host(m: mjx.Model) -> _HostModel:
    flat, treedef = jax.tree_util.tree_flatten_with_path(m)
    leaves = tuple(np.array(v) for _, v in flat)
    for leaf in leaves:     # kept and shared between batches: nothing may write to it
        leaf.flags.writeable = False
    paths = _PATHS.get(treedef)
    if paths is None:
        paths = _PATHS[treedef] = tuple(jax.tree_util.keystr(p, simple=True, separator=".") for p, _ in flat)
    return _HostModel(treedef, paths, leaves, dict(_static_items(m)))


def _check_static(models: Sequence[_HostModel]) -> None:
    """Raise ModelMismatchError naming the static fields in which a model differs."""
    ref = models[0].static
    seen = {id(models[0])}
    for k, m in enumerate(models[1:], start=1):
        if id(m) in seen:   # a kept model met again in the batch: checked already
            continue
        seen.add(id(m))
        bad = [(path, v) for path, v in m.static.items() if not _same(ref[path], v)]
        if bad:
            path, v = bad[0]
            names = ", ".join(f"'{p}'" for p, _ in bad[:6]) + (", ..." if len(bad) > 6 else "")
            raise ModelMismatchError(
                f"model {k} differs from model 0 in static field(s) {names} "
                f"(e.g. {path} = {_short(v)} here, {_short(ref[path])} in model 0); a batch needs one "
                f"structure: compile every genome with the same max_modules and configs")
    if len({m.treedef for m in models}) != 1:  # a kind of metadata that _static_items does not see
        raise ModelMismatchError("models have different pytree structures")


def _short(v) -> str:
    text = np.array2string(v, threshold=8) if isinstance(v, np.ndarray) else repr(v)
    return text if len(text) < 80 else text[:77] + "..."


def stack_models(models: Sequence[mujoco.MjModel], device: jax.Device | None = None,
                 force: Sequence[str] = ()) -> tuple[mjx.Model, mjx.Model]:
    """Stack compiled models of one structure into one batched mjx.Model.

    Returns ``(batched, in_axes)``. A leaf that differs between the models is
    stacked along a new leading axis of size P = len(models) and its in_axes
    leaf is 0; a leaf equal in every model is kept once, in_axes None. Paths in
    ``force`` (e.g. ``"body_mass"``, ``"opt.timestep"``) are stacked even when
    equal, so that callers can keep one in_axes (one jit) across populations.
    Use as ``jax.vmap(f, in_axes=(in_axes, 0))(batched, data)``.

    The comparison and stacking run on the host CPU device; the result is put
    on ``device`` (default: JAX's default device) in one transfer.
    """
    if not models:
        raise ValueError("stack_models needs at least one model")
    return _stack([_put_host(m) for m in models], device, force)


def _stack(models: Sequence[_HostModel], device, force) -> tuple[mjx.Model, mjx.Model]:
    """:func:`stack_models` of models taken apart on the host."""
    _check_static(models)
    # A kept model met twice in the batch is one object: it is compared once.
    distinct = list({id(m): m for m in models}.values())
    force = set(force)
    paths = models[0].paths
    unknown = force - set(paths)
    if unknown:
        raise ValueError(f"force names no leaf of mjx.Model: {sorted(unknown)}")
    leaves, axes = [], []
    for j, path in enumerate(paths):
        first = distinct[0].leaves[j]
        if path in force or not all(_same(first, m.leaves[j]) for m in distinct[1:]):
            leaves.append(np.stack([m.leaves[j] for m in models]))
            axes.append(0)
        else:
            leaves.append(first)
            axes.append(None)
    device = device or jax.local_devices()[0]
    treedef = models[0].treedef
    batched = jax.device_put(jax.tree_util.tree_unflatten(treedef, leaves), device)
    return batched, jax.tree_util.tree_unflatten(treedef, axes)


def _genome_list(genomes) -> list[G.Genome]:
    """A list of host genomes from a list or from one Genome with a leading axis."""
    if isinstance(genomes, G.Genome):
        g = G.to_numpy(genomes)
        if g.types.ndim == 1:
            return [g]
        return [jax.tree_util.tree_map(lambda x: x[i], g) for i in range(g.types.shape[0])]
    return [G.to_numpy(g) for g in genomes]


def batch_models(genomes, morph: MorphologyConfig = MorphologyConfig(),
                 phys: PhysicsConfig = PhysicsConfig(), *, max_modules: int | None = None,
                 timestep: float | None = None, device: jax.Device | None = None,
                 force: Sequence[str] = ()) -> tuple[mjx.Model, mjx.Model]:
    """Padded templates of a population, batched: ``(mjx.Model[P], in_axes)``.

    ``genomes`` is a list of host genomes or one :class:`Genome` whose leaves
    have a leading population axis [P, M]. ``max_modules`` defaults to the
    genomes' slot count M. Each genome is compiled on its own
    (:func:`padded_model`), and kept, so that a genome met again with the
    same settings is not compiled again (the last 1,024 are kept); then the
    leaves that differ are stacked as in :func:`stack_models`.
    """
    gs = _genome_list(genomes)
    if not gs:
        raise ValueError("batch_models needs at least one genome")
    slots = max_modules or gs[0].max_modules
    return _stack([_host_model(g, slots, morph, phys, timestep) for g in gs], device, force)


# Compiled genomes, kept: an evolution's populations repeat many genomes (about
# half of a paper sweep's generation is a genome seen before), and compiling
# one (its MJCF, then its arrays: :func:`_read_model`) is most of the host's work between
# generations. An entry takes about 80 kB of host memory (a 9 kB model, then
# the arrays' and the metadata's Python objects); nothing writes to it.
_HOST_MODELS: collections.OrderedDict = collections.OrderedDict()
_HOST_MODELS_KEPT = 1024


def _host_model(g: G.Genome, slots: int, morph: MorphologyConfig, phys: PhysicsConfig,
                timestep: float | None) -> _HostModel:
    """``put_model(padded_model(g, ...))`` taken apart on the host, from the cache where it is there."""
    structure = (slots, morph, phys, timestep)
    key = (tuple((a.dtype.str, a.shape, a.tobytes()) for a in (g.types, g.parent, g.face, g.live)), structure)
    model = _HOST_MODELS.get(key)
    if model is None:
        model = _read_model(padded_model(g, slots, morph, phys, timestep=timestep), structure)
        _HOST_MODELS[key] = model
        if len(_HOST_MODELS) > _HOST_MODELS_KEPT:
            _HOST_MODELS.popitem(last=False)
    else:
        _HOST_MODELS.move_to_end(key)
    return model


def _attribute_path(m: mujoco.MjModel, path: str) -> tuple[str, ...] | None:
    """The MjModel attributes that an mjx.Model field is read from, or None
    for a field that mjx.put_model derives (those under ``_impl`` that MjModel
    lacks). ``_impl`` holds one backend's fields; MjModel has them at the top."""
    names = tuple(n for n in path.split(".") if n != "_impl")
    o = m
    for n in names:
        if not hasattr(o, n):
            return None
        o = getattr(o, n)
    return names


@dataclasses.dataclass
class _Reader:
    """How to take a padded template apart without ``mjx.put_model``, learnt
    from one model that went through it. Every leaf of an mjx.Model (all 129
    in MJX 3.17) is an MjModel attribute cast to the leaf's dtype and shape;
    so are the static fields but a few that put_model derives from the
    friction losses, height fields, meshes, tendons and wraps, which a padded
    template has by its structure, not by its genome's numbers: those are
    taken from the model it learnt from. put_model's own work (it moves each
    of the ~130 arrays onto a device and recasts it, then _host copies it
    back) was three quarters of compiling a body; reading the attributes is
    a small part of it. Its first :data:`_CHECKED` models are built both
    ways and compared; one that differs in any field turns it off."""
    ref: _HostModel
    leaf_attrs: tuple
    static_attrs: dict
    checked: int = 0
    trusted: bool = True

    @classmethod
    def learn(cls, m: mujoco.MjModel, ref: _HostModel) -> "_Reader | None":
        leaf_attrs = tuple(_attribute_path(m, p) for p in ref.paths)
        if any(a is None for a in leaf_attrs):
            return None
        return cls(ref, leaf_attrs, {p: _attribute_path(m, p) for p in ref.static})

    def read(self, m: mujoco.MjModel) -> _HostModel:
        def get(names):
            o = m
            for n in names:
                o = getattr(o, n)
            return o

        def cast(value, like):      # as put_model gives it: the dtype and shape, or the Python type
            if isinstance(like, np.ndarray):
                return np.array(value, dtype=like.dtype).reshape(like.shape)
            return type(like)(value)

        leaves = tuple(cast(get(a), like) for a, like in zip(self.leaf_attrs, self.ref.leaves))
        for leaf in leaves:
            leaf.flags.writeable = False
        static = {p: v if self.static_attrs[p] is None else cast(get(self.static_attrs[p]), v)
                  for p, v in self.ref.static.items()}
        return _HostModel(self.ref.treedef, self.ref.paths, leaves, static)


_CHECKED = 8
_READERS: dict = {}     # structure (slots, configs, timestep) -> _Reader, or None where it cannot be used


def _same_model(a: _HostModel, b: _HostModel) -> bool:
    return (a.treedef == b.treedef and len(a.leaves) == len(b.leaves)
            and all(x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y, equal_nan=True)
                    for x, y in zip(a.leaves, b.leaves))
            and a.static.keys() == b.static.keys() and all(_same(a.static[k], b.static[k]) for k in a.static))


def _put_host(m: mujoco.MjModel) -> _HostModel:
    return _host(put_model(m, device=jax.local_devices(backend="cpu")[0]))


def _read_model(m: mujoco.MjModel, structure) -> _HostModel:
    """``_host(put_model(m))`` for a padded template of ``structure``, read
    from its attributes once a :class:`_Reader` for the structure is trusted."""
    reader = _READERS.get(structure, False)
    if reader is False:
        model = _put_host(m)
        _READERS[structure] = _Reader.learn(m, model)
        return model
    if reader is None or not reader.trusted:
        return _put_host(m)
    try:
        model = reader.read(m)
    except (ValueError, TypeError):     # a shape or kind unlike the structure's: put_model says what differs
        return _put_host(m)
    if reader.checked < _CHECKED:
        reader.checked += 1
        checked = _put_host(m)
        if not _same_model(model, checked):
            reader.trusted = False
            return checked
    return model


def model_slice(batched: mjx.Model, in_axes: mjx.Model, i: int) -> mjx.Model:
    """Member i of a batch from :func:`stack_models` as an unbatched mjx.Model."""
    return jax.tree_util.tree_map(lambda ax, x: x if ax is None else x[i], in_axes, batched,
                                  is_leaf=lambda x: x is None)
