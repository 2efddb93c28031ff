"""Canonical form of a genome: one string per design, whatever its orientation.

Two genomes are the same design when a proper rotation of the lattice (one of
24) and a reordering of children turns one into the other. Every child sits on
a distinct face of its parent, so a node is written as its type followed by its
six face slots in a fixed order, which makes child order irrelevant; the
canonical string is the smallest such writing over the 24 rotations.
"""

from __future__ import annotations

import hashlib
import itertools
from functools import lru_cache

import numpy as np

from spacemod_mjx import genome as G


@lru_cache(maxsize=1)
def rotations() -> np.ndarray:
    """The 24 proper rotations of the cube lattice: int [24, 3, 3]."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            m = np.zeros((3, 3), dtype=np.int32)
            for row, (col, s) in enumerate(zip(perm, signs)):
                m[row, col] = s
            if round(np.linalg.det(m)) == 1:
                out.append(m)
    return np.stack(out)


@lru_cache(maxsize=1)
def face_maps() -> np.ndarray:
    """face_maps()[r, f]: the face that face f becomes under rotation r: int [24, 6]."""
    dirs = G.FACE_DIRS
    rotated = np.einsum("rij,fj->rfi", rotations(), dirs)
    return np.argmax(np.all(rotated[:, :, None, :] == dirs[None, None, :, :], axis=-1), axis=-1)


def _write(node: int, types, children, fmap) -> str:
    slots = ["."] * 6
    for child, face in children[node]:
        slots[fmap[face]] = _write(child, types, children, fmap)
    return f"{types[node]}(" + ",".join(slots) + ")"


def canonical_string(g: G.Genome) -> str:
    """Orientation- and order-free text of a host genome."""
    g = G.to_numpy(g)
    live = np.flatnonzero(g.live)
    children = {int(i): [] for i in live}
    for i in live[1:]:
        children[int(g.parent[i])].append((int(i), int(g.face[i])))
    types = [int(t) for t in g.types]
    return min(_write(0, types, children, fmap) for fmap in face_maps())


def canonical_hash(g: G.Genome) -> str:
    """Hex digest of the canonical string, a key for de-duplication caches."""
    return hashlib.sha256(canonical_string(g).encode()).hexdigest()[:16]


def rotate(g: G.Genome, r: int) -> G.Genome:
    """The same genome with every face turned by rotation ``r`` (0..23)."""
    g = G.to_numpy(g)
    fmap = face_maps()[r]
    face = np.where(g.face >= 0, fmap[np.clip(g.face, 0, 5)], -1).astype(np.int32)
    return G.Genome(types=g.types.copy(), parent=g.parent.copy(), face=face, live=g.live.copy())
