"""The canonical form: one string per design, whatever its orientation or child order."""

import numpy as np
from hypothesis import given, settings, strategies as st

from spacemod_mjx import canonical as C
from spacemod_mjx import genome as G
from spacemod_mjx import genome_json as J

from conftest import GENOMES, POP, member, random_population


def reorder(g, rng):
    """Renumber the slots in a random topological order (children shuffled)."""
    g = G.to_numpy(g)
    n = int(g.live.sum())
    placed, order = {0}, [0]
    while len(order) < n:
        ready = [i for i in range(n) if i not in placed and g.parent[i] in placed]
        pick = int(rng.choice(ready))
        placed.add(pick)
        order.append(pick)
    new = {old: i for i, old in enumerate(order)}
    return G.from_lists([int(g.types[o]) for o in order],
                        [-1] + [new[int(g.parent[o])] for o in order[1:]],
                        [-1] + [int(g.face[o]) for o in order[1:]], g.types.shape[0])


def test_rotations_are_the_24_proper_ones():
    r = C.rotations()
    assert r.shape == (24, 3, 3)
    assert all(round(np.linalg.det(m)) == 1 for m in r)
    assert len({m.tobytes() for m in r}) == 24
    # Each face map is a permutation that keeps opposite faces opposite.
    for fmap in C.face_maps():
        assert sorted(fmap) == list(range(6))
        assert all(fmap[f ^ 1] == fmap[f] ^ 1 for f in range(6))


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_invariant_under_rotation_and_child_order(seed):
    pop, _, _ = random_population(seed)
    rng = np.random.default_rng(seed)
    for i in range(POP):
        g = G.to_numpy(member(pop, i))
        h = C.canonical_hash(g)
        moved = reorder(C.rotate(g, int(rng.integers(24))), rng)
        assert not G.host_violations(moved).any()  # rotating and renumbering keeps every rule
        assert C.canonical_hash(moved) == h


def test_different_designs_differ():
    fig1 = J.load(GENOMES / "paper_fig1.json")
    cross = J.load(GENOMES / "symmetric_cross.json")
    assert C.canonical_hash(fig1) != C.canonical_hash(cross)
    # One changed module type is a different design.
    other = fig1.replace(types=fig1.types.copy())
    other.types[1] = G.AUXILIARY
    assert C.canonical_hash(other) != C.canonical_hash(fig1)
    # Distinct random designs rarely collide: the hash separates all but true repeats.
    pop, _, _ = random_population(1, lo=10)
    strings = {C.canonical_string(G.to_numpy(member(pop, i))) for i in range(POP)}
    hashes = {C.canonical_hash(G.to_numpy(member(pop, i))) for i in range(POP)}
    assert len(strings) == len(hashes) == POP
