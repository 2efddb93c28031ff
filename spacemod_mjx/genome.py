"""The morphology genome in its fixed-size array form, and its validity rules.

A genome is the paper's multiway tree G = {V, F, E, D} (section 2.1). On the
device it is a :class:`Genome` pytree with ``max_modules`` slots, so that a whole
population is one batch of arrays. The live slots are always a prefix
``0..n-1`` in topological order (every parent has a smaller index than its
child); the remaining slots are blank (``-1`` everywhere).

Every rule is a pure JAX function of that array form. The JSON loader calls the
same functions (``genome_json.py``), so the rules have one implementation.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from spacemod_mjx.config import GenomeConfig

MODULE_TYPES = ("control", "auxiliary", "energy", "propulsion", "connector")
CONTROL, AUXILIARY, ENERGY, PROPULSION, CONNECTOR = range(5)
N_TYPES = len(MODULE_TYPES)

FACES = ("+x", "-x", "+y", "-y", "+z", "-z")
"""Face index f: axis f // 2, sign + for even f. ``f ^ 1`` is the opposite face."""

FACE_DIRS = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.int32
)


def face_to_paper(face: int) -> int:
    """Face index -> the paper's signed edge weight (+1 -1 +2 -2 +3 -3)."""
    return (face // 2 + 1) * (1 if face % 2 == 0 else -1)


def paper_to_face(weight: int) -> int:
    """The paper's signed edge weight -> face index."""
    return 2 * (abs(weight) - 1) + (1 if weight < 0 else 0)


@struct.dataclass
class Genome:
    """A genome with M = max_modules slots. Leaves may be numpy or JAX arrays.

    types:  int32 [M]  module type 0..4, -1 in a blank slot.
    parent: int32 [M]  parent slot, -1 for the root and blank slots.
    face:   int32 [M]  face of the parent the module sits on, -1 for root/blank.
    live:   bool  [M]  slot holds a module; always a prefix of the slots.
    """

    types: jax.Array
    parent: jax.Array
    face: jax.Array
    live: jax.Array

    @property
    def max_modules(self) -> int:
        return self.types.shape[-1]

    def num_modules(self):
        """Number of live modules: int32 [] (or [...] when batched)."""
        return jnp.sum(self.live, axis=-1, dtype=jnp.int32)


def blank(max_modules: int) -> Genome:
    """A genome with no live slot (numpy leaves)."""
    full = np.full((max_modules,), -1, dtype=np.int32)
    return Genome(types=full, parent=full.copy(), face=full.copy(),
                  live=np.zeros((max_modules,), dtype=bool))


def from_lists(types, parents, faces, max_modules: int) -> Genome:
    """Host constructor from per-module lists (root has parent and face -1).

    Raises ValueError when there are more modules than slots.
    """
    n = len(types)
    if n > max_modules:
        raise ValueError(f"{n} modules exceeds max_modules = {max_modules} [rule 8]")
    g = blank(max_modules)
    t, p, f, live = (np.array(x) for x in (g.types, g.parent, g.face, g.live))
    t[:n], p[:n], f[:n], live[:n] = types, parents, faces, True
    return Genome(types=t, parent=p, face=f, live=live)


def to_numpy(g: Genome) -> Genome:
    return jax.tree_util.tree_map(np.asarray, g)


def equal(a: Genome, b: Genome) -> bool:
    """Host check: same modules in the same slots."""
    return all(np.array_equal(np.asarray(x), np.asarray(y))
               for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))


def cells(g: Genome) -> jax.Array:
    """Lattice cell of every slot: int32 [M, 3]; the root sits at the origin.

    Blank slots get the root's cell; callers mask them with ``g.live``. One
    scan in slot order suffices because parents precede their children.
    """
    g = jax.tree_util.tree_map(jnp.asarray, g)
    dirs = jnp.asarray(FACE_DIRS)
    m = g.types.shape[0]

    def place(acc, i):
        p = jnp.clip(g.parent[i], 0, m - 1)
        step = jnp.where(g.live[i] & (g.parent[i] >= 0), 1, 0) * dirs[jnp.clip(g.face[i], 0, 5)]
        cell = jnp.where(i == 0, jnp.zeros(3, jnp.int32), acc[p] + step)
        return acc.at[i].set(cell), None

    out, _ = jax.lax.scan(place, jnp.zeros((m, 3), jnp.int32), jnp.arange(m))
    return out


# Rule table: (code, rule number in docs/genome-format.md). A violation is
# reported at one node; the JSON layer turns (rule, node) into a sentence.
RULES = (
    "structure",      # array form only: prefix of live slots, ranges, parent < child
    "root_control",   # rule 1: node 0 is control
    "extra_control",  # rule 1: no other control module
    "prop_parent",    # rule 3: a propulsion module hangs on an energy module
    "prop_leaf",      # rule 3: nothing hangs on a propulsion module
    "energy_one_prop",  # rule 4
    "face_taken",     # rule 6: one child per face
    "face_back",      # rule 6: no child on the face pointing back at the parent
    "collision",      # rule 5
    "plume",          # rule 7
    "no_auxiliary",   # rule 2 (reported at node 0; it concerns the whole genome)
    "no_propulsion",  # rule 9, when GenomeConfig.require_propulsion (whole genome, as rule 2)
)
WHOLE_GENOME = ("no_auxiliary", "no_propulsion")
RULE_NUMBER = dict(structure=0, root_control=1, extra_control=1, prop_parent=3,
                   prop_leaf=3, energy_one_prop=4, face_taken=6, face_back=6,
                   collision=5, plume=7, no_auxiliary=2, no_propulsion=9)


def violations(g: Genome, cfg: GenomeConfig = GenomeConfig()) -> jax.Array:
    """Which rule each node breaks: bool [len(RULES), M]. Pure and vmappable."""
    g = jax.tree_util.tree_map(jnp.asarray, g)
    m = g.types.shape[0]
    idx = jnp.arange(m)
    live = g.live
    nonroot = live & (idx > 0)
    p = jnp.clip(g.parent, 0, m - 1)
    t = g.types
    tp = t[p]

    prefix = live == (idx < jnp.sum(live))
    structure = (
        ~prefix
        | (idx == 0) & ~live
        | live & ((t < 0) | (t >= N_TYPES))
        | (idx == 0) & live & ((g.parent != -1) | (g.face != -1))
        | nonroot & ((g.parent < 0) | (g.parent >= idx) | (g.face < 0) | (g.face > 5))
        | ~live & ((t != -1) | (g.parent != -1) | (g.face != -1))
    )

    root_control = (idx == 0) & live & (t != CONTROL)
    extra_control = nonroot & (t == CONTROL) & cfg.single_control
    is_prop = nonroot & (t == PROPULSION)
    prop_parent = is_prop & (tp != ENERGY)
    prop_leaf = nonroot & (tp == PROPULSION)

    # earlier[i, j]: node j is live and comes before node i.
    earlier = live[None, :] & (idx[None, :] < idx[:, None])
    sibling = earlier & nonroot[None, :] & (g.parent[None, :] == g.parent[:, None])
    energy_one_prop = is_prop & (tp == ENERGY) & jnp.any(sibling & is_prop[None, :], axis=1)
    face_taken = nonroot & jnp.any(sibling & (g.face[None, :] == g.face[:, None]), axis=1)
    face_back = nonroot & (g.parent > 0) & (g.face == (g.face[p] ^ 1))

    c = cells(g)
    same_cell = jnp.all(c[:, None, :] == c[None, :, :], axis=-1)
    collision = live & jnp.any(earlier & same_cell, axis=1)

    front = c + jnp.asarray(FACE_DIRS)[jnp.clip(g.face, 0, 5)]
    blocked = jnp.any(live[None, :] & jnp.all(front[:, None, :] == c[None, :, :], axis=-1), axis=1)
    plume = is_prop & blocked & cfg.plume_rule

    no_aux = (idx == 0) & ~jnp.any(live & (t == AUXILIARY))
    no_prop = ((idx == 0) & ~jnp.any(live & (t == PROPULSION)) if cfg.require_propulsion
               else jnp.zeros_like(no_aux))

    out = jnp.stack([structure, root_control, extra_control, prop_parent, prop_leaf,
                     energy_one_prop, face_taken, face_back, collision, plume, no_aux, no_prop])
    # A malformed genome makes every other rule meaningless; report only that.
    return jnp.where(jnp.any(structure), out.at[1:].set(False), out)


def is_valid(g: Genome, cfg: GenomeConfig = GenomeConfig()) -> jax.Array:
    """True when the genome breaks no rule: bool []. Pure and vmappable."""
    return ~jnp.any(violations(g, cfg))


@functools.lru_cache(maxsize=None)
def _jit_violations(cfg: GenomeConfig):
    return jax.jit(lambda g: violations(g, cfg))


def host_violations(g: Genome, cfg: GenomeConfig = GenomeConfig()) -> np.ndarray:
    """``violations`` for one host genome, through one cached compiled function."""
    return np.asarray(_jit_violations(cfg)(jax.tree_util.tree_map(jnp.asarray, g)))


_jit_cells = jax.jit(cells)


def host_cells(g: Genome) -> np.ndarray:
    """``cells`` for one host genome, compiled once: int32 [M, 3]."""
    return np.asarray(_jit_cells(jax.tree_util.tree_map(jnp.asarray, g)))
