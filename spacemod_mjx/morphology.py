"""What a genome's body is physically: mass properties, thrusters, and the
paper's morphology metrics f_s, f_c, f_m (section 3.2).

All functions are pure JAX over one :class:`~spacemod_mjx.genome.Genome` and
vmap over a population. Lengths are in metres unless a docstring says
"lattice units" (one module edge).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from spacemod_mjx import genome as G
from spacemod_mjx.config import MorphologyConfig


@struct.dataclass
class MassProperties:
    """mass: [] kg; com: [3] m in the genome frame (root cell at the origin);
    inertia: [3, 3] kg m^2 about the centre of mass."""

    mass: jax.Array
    com: jax.Array
    inertia: jax.Array


@struct.dataclass
class Thrusters:
    """One entry per slot; ``mask`` marks the slots that hold a propulsion module.

    mask:    bool [M]
    pos:     [M, 3] centre of the nozzle face, m, genome frame.
    exhaust: [M, 3] unit vector along the exhaust; thrust pushes along -exhaust.
    face:    int32 [M] face index the nozzle points along (= the module's face).
    """

    mask: jax.Array
    pos: jax.Array
    exhaust: jax.Array
    face: jax.Array


def module_centres(g: G.Genome, cfg: MorphologyConfig = MorphologyConfig()) -> jax.Array:
    """Centre of every slot's cube, m, genome frame: [M, 3] (blank slots at 0)."""
    return jnp.where(jnp.asarray(g.live)[:, None], G.cells(g) * cfg.module_edge, 0.0)


def mass_properties(g: G.Genome, cfg: MorphologyConfig = MorphologyConfig()) -> MassProperties:
    """Solid cubes of equal mass k: the assembly's mass, centre and inertia."""
    live = jnp.asarray(g.live)
    x = module_centres(g, cfg)
    n = jnp.sum(live)
    k = cfg.module_mass
    com = jnp.sum(x, axis=0) / n
    r = jnp.where(live[:, None], x - com, 0.0)
    own = k * cfg.module_edge ** 2 / 6.0  # a solid cube about its own centre
    parallel = k * (jnp.sum(r * r) * jnp.eye(3) - jnp.sum(r[:, :, None] * r[:, None, :], 0))
    inertia = n * own * jnp.eye(3) + parallel
    return MassProperties(mass=n * k, com=com, inertia=inertia)


def thrusters(g: G.Genome, cfg: MorphologyConfig = MorphologyConfig()) -> Thrusters:
    """Nozzles: a propulsion module's operative face is the one opposite its
    connection face, so its exhaust points along its own ``face``."""
    mask = jnp.asarray(g.live) & (jnp.asarray(g.types) == G.PROPULSION)
    face = jnp.where(mask, jnp.asarray(g.face), -1)
    exhaust = jnp.where(mask[:, None], jnp.asarray(G.FACE_DIRS, jnp.float32)[jnp.clip(face, 0, 5)], 0.0)
    pos = jnp.where(mask[:, None], module_centres(g, cfg) + 0.5 * cfg.module_edge * exhaust, 0.0)
    return Thrusters(mask=mask, pos=pos, exhaust=exhaust, face=face)


def thrust_counts(g: G.Genome) -> tuple[jax.Array, jax.Array]:
    """The paper's q+ and q-: int32 [3] each.

    q+[a] counts the propulsion modules whose thrust pushes the body along +a
    (nozzle pointing along -a); q-[a] those that push along -a.
    """
    mask = jnp.asarray(g.live) & (jnp.asarray(g.types) == G.PROPULSION)
    face = jnp.asarray(g.face)
    counts = jnp.sum(mask[:, None] & (face[:, None] == jnp.arange(6)[None, :]), axis=0, dtype=jnp.int32)
    # Nozzle on -a (odd face) pushes along +a.
    return counts[1::2], counts[0::2]


def symmetry(g: G.Genome) -> jax.Array:
    """f_s = (x_s + y_s + z_s) / 3n, in [0, 1]: float32 [].

    x_s counts the modules whose mirror image in the plane through the centre
    of mass normal to X_B is the centre of a module of the same type; for a
    propulsion module the partner's nozzle must also be the mirror of its own,
    so symmetric thrust is what is counted. A module lying on the plane is its
    own partner. A body mirror-symmetric about all three planes has f_s = 1.
    """
    live = jnp.asarray(g.live)
    types = jnp.asarray(g.types)
    face = jnp.asarray(g.face)
    c = G.cells(g)
    n = jnp.sum(live)
    # Mirror of c about the COM plane is 2*com - c; scaled by n it stays integer.
    twice_sum = 2 * jnp.sum(jnp.where(live[:, None], c, 0), axis=0)
    total = 0
    for a in range(3):
        mirrored = (n * c).at[:, a].set(twice_sum[a] - n * c[:, a])
        hit = jnp.all(n * c[None, :, :] == mirrored[:, None, :], axis=-1)
        same = types[:, None] == types[None, :]
        # The mirror of a nozzle along axis a flips its sign: face ^ 1.
        mirror_face = jnp.where(face // 2 == a, face ^ 1, face)
        nozzle_ok = (types[:, None] != G.PROPULSION) | (mirror_face[:, None] == face[None, :])
        partner = jnp.any(hit & same & nozzle_ok & live[None, :], axis=1) & live
        total = total + jnp.sum(partner)
    return total / (3.0 * n)


def centrality(g: G.Genome) -> jax.Array:
    """f_c = sum_i |X_i - X_c| / 3n in lattice units (paper eq. 13): float32 [].

    |.| is the Euclidean norm; lattice units keep f_c independent of the
    configured module edge. Smaller is more compact.
    """
    live = jnp.asarray(g.live)
    c = G.cells(g).astype(jnp.float32)
    n = jnp.sum(live)
    com = jnp.sum(jnp.where(live[:, None], c, 0.0), axis=0) / n
    d = jnp.linalg.norm(jnp.where(live[:, None], c - com, 0.0), axis=-1)
    return jnp.sum(d) / (3.0 * n)


def type_counts(g: G.Genome) -> jax.Array:
    """Modules of each type: int32 [5]."""
    live = jnp.asarray(g.live)
    types = jnp.asarray(g.types)
    return jnp.sum(live[:, None] & (types[:, None] == jnp.arange(G.N_TYPES)[None, :]), axis=0,
                   dtype=jnp.int32)


def module_cost(g: G.Genome, cfg: MorphologyConfig = MorphologyConfig()) -> jax.Array:
    """f_m = sum_i n_i c_i (paper eq. 14): float32 []."""
    return jnp.dot(type_counts(g).astype(jnp.float32), jnp.asarray(cfg.costs, jnp.float32))


@struct.dataclass
class Metrics:
    """Per-genome summary (each [] unless noted)."""

    f_s: jax.Array
    f_c: jax.Array
    f_m: jax.Array
    mass: jax.Array
    counts: jax.Array      # int32 [5] modules per type
    q_plus: jax.Array      # int32 [3]
    q_minus: jax.Array     # int32 [3]


def metrics(g: G.Genome, cfg: MorphologyConfig = MorphologyConfig()) -> Metrics:
    q_plus, q_minus = thrust_counts(g)
    return Metrics(f_s=symmetry(g), f_c=centrality(g), f_m=module_cost(g, cfg),
                   mass=jnp.sum(jnp.asarray(g.live)) * cfg.module_mass,
                   counts=type_counts(g), q_plus=q_plus, q_minus=q_minus)
