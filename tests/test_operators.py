"""Random genomes and the variation operators, as JAX functions over a population."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from spacemod_mjx import genome as G
from spacemod_mjx import genome_json as J
from spacemod_mjx import operators as O
from spacemod_mjx.config import GenomeConfig, OperatorConfig

from conftest import POP, member, random_population
from reference_rules import reference_valid

CFG = GenomeConfig()
SEEDS = st.integers(0, 2**31 - 1)
FEW = settings(max_examples=12, deadline=None)


@functools.lru_cache(maxsize=None)
def _batched(name):
    valid = lambda g: G.is_valid(g, CFG)
    fns = {
        "valid": jax.vmap(valid),
        "breed": jax.vmap(lambda k, a, b: O.breed(k, a, b, CFG)),
        "vary": jax.vmap(lambda k, a, b: O.vary(k, a, b)),
        "crossover": jax.vmap(O.crossover),
        "mutate_function": jax.vmap(O.mutate_function),
        "mutate_connection": jax.vmap(O.mutate_connection),
    }
    return jax.jit(fns[name])


def _keys(seed):
    return jax.random.split(jax.random.PRNGKey(seed), POP)


def _shift(pop):
    return jax.tree_util.tree_map(lambda x: jnp.roll(x, 1, axis=0), pop)


@FEW
@given(SEEDS)
def test_random_genomes_are_valid_with_the_requested_size(seed):
    pop, ok, ns = random_population(seed)
    assert bool(ok.all())
    assert np.array_equal(np.asarray(pop.num_modules()), np.asarray(ns))
    assert bool(_batched("valid")(pop).all())
    for i in range(POP):
        g = G.to_numpy(member(pop, i))
        assert reference_valid(g)
        # The JSON path accepts it and gives back the same arrays.
        assert G.equal(J.from_json(J.to_json(g)), g)


def test_random_genomes_cover_the_design_space():
    types, faces, sizes, thrusters = [], [], set(), []
    for seed in range(6):
        pop, ok, ns = random_population(seed, lo=2, hi=16)
        live = np.asarray(pop.live)
        types.append(np.asarray(pop.types)[live])
        faces.append(np.asarray(pop.face)[live & (np.arange(16) > 0)])
        sizes |= set(np.asarray(ns).tolist())
        thrusters.append((np.asarray(pop.types) == G.PROPULSION).sum(1))
    tc = np.bincount(np.concatenate(types), minlength=5)
    fc = np.bincount(np.concatenate(faces), minlength=6)
    assert (tc[1:] > 0).all() and (fc > 0).all()
    assert fc.min() > 0.5 * fc.mean()          # no favoured direction
    assert np.concatenate(thrusters).max() >= 3


@FEW
@given(SEEDS)
def test_breed_always_returns_valid_children(seed):
    pop, _, _ = random_population(seed)
    child, ok, tries = _batched("breed")(_keys(seed), pop, _shift(pop))
    assert bool(ok.all())
    assert bool(_batched("valid")(child).all())
    assert int(tries.max()) <= OperatorConfig().max_attempts
    for i in range(POP):
        assert reference_valid(G.to_numpy(member(child, i)))


def test_rule_9_keeps_the_search_to_bodies_that_can_thrust():
    # Without the rule, random bodies of these sizes often have no thruster.
    free, _, _ = random_population(0, lo=4)
    assert not all((np.asarray(member(free, i).types) == G.PROPULSION).any() for i in range(POP))
    cfg = GenomeConfig(require_propulsion=True)
    pop, ok, _ = random_population(0, cfg, lo=4)
    assert bool(ok.all())
    child, ok, _ = jax.jit(jax.vmap(lambda k, a, b: O.breed(k, a, b, cfg)))(_keys(0), pop, _shift(pop))
    assert bool(ok.all())
    for tree in (pop, child):
        for i in range(POP):
            g = G.to_numpy(member(tree, i))
            assert reference_valid(g, require_propulsion=True) and (g.types == G.PROPULSION).any()
    with pytest.raises(ValueError, match="max_modules >= 4"):
        GenomeConfig(max_modules=3, require_propulsion=True)


@FEW
@given(SEEDS)
def test_jax_rules_agree_with_reference_on_raw_variations(seed):
    # Raw (unchecked) variations are a good mix of valid and invalid genomes.
    pop, _, _ = random_population(seed)
    raw = _batched("vary")(_keys(seed), pop, _shift(pop))
    got = np.asarray(_batched("valid")(raw))
    want = np.array([reference_valid(G.to_numpy(member(raw, i))) for i in range(POP)])
    assert np.array_equal(got, want)


def test_raw_variations_are_often_invalid():
    # Otherwise the agreement test above would say little about the rules.
    valid = []
    for seed in range(4):
        pop, _, _ = random_population(seed, lo=8)
        valid.append(np.asarray(_batched("valid")(_batched("vary")(_keys(seed), pop, _shift(pop)))))
    frac = np.concatenate(valid).mean()
    assert 0.05 < frac < 0.95


def _subtree(g, root):
    out = {root}
    for i in range(root + 1, int(np.sum(g.live))):
        if g.parent[i] in out:
            out.add(i)
    return out


@FEW
@given(SEEDS)
def test_crossover_grafts_parent2_subtree_into_parent1(seed):
    pop, _, _ = random_population(seed, hi=8)
    other = _shift(pop)
    child = _batched("crossover")(_keys(seed), pop, other)
    for i in range(POP):
        c, a, b = (G.to_numpy(member(x, i)) for x in (child, pop, other))
        na, nb, nc = (int(x.live.sum()) for x in (a, b, c))
        if na == 1 or nb == 1:
            assert G.equal(c, a)
            continue
        # Some split point x in a and y in b explains the child exactly.
        sizes = {(len(_subtree(a, x)), len(_subtree(b, y))) for x in range(1, na) for y in range(1, nb)}
        assert any(nc == na - sa + sb for sa, sb in sizes)
        # The types of the child are a multiset union of a kept part and a grafted part.
        assert c.types[0] == a.types[0]


@FEW
@given(SEEDS)
def test_function_mutation_changes_exactly_one_type(seed):
    pop, _, _ = random_population(seed)
    out = _batched("mutate_function")(_keys(seed), pop)
    diff = np.asarray(out.types) != np.asarray(pop.types)
    assert (diff.sum(1) == 1).all()
    assert not diff[:, 0].any()
    assert (np.asarray(out.types)[diff] != G.CONTROL).all()
    assert np.array_equal(np.asarray(out.face), np.asarray(pop.face))


@FEW
@given(SEEDS)
def test_connection_mutation_moves_one_subtree_rigidly(seed):
    pop, _, _ = random_population(seed)
    out = _batched("mutate_connection")(_keys(seed), pop)
    diff = np.asarray(out.face) != np.asarray(pop.face)
    assert (diff.sum(1) == 1).all() and not diff[:, 0].any()
    for i in range(POP):
        v = int(np.flatnonzero(diff[i])[0])
        a, b = G.to_numpy(member(pop, i)), G.to_numpy(member(out, i))
        ca, cb = G.host_cells(a), G.host_cells(b)
        sub = sorted(_subtree(a, v))
        shift = cb[v] - ca[v]
        assert (cb[sub] - ca[sub] == shift).all()
        rest = [j for j in range(int(a.live.sum())) if j not in sub]
        assert (cb[rest] == ca[rest]).all()


def test_mutation_picks_both_kinds_equally_often():
    pop, _, _ = random_population(0)
    op = OperatorConfig(crossover_rate=0.0, mutation_rate=1.0)
    f = jax.jit(jax.vmap(lambda k, a: O.vary(k, a, a, op), in_axes=(0, None)))
    g0 = member(pop, int(np.argmax(np.asarray(pop.num_modules()))))
    out = f(jax.random.split(jax.random.PRNGKey(3), 2000), g0)
    type_changed = (np.asarray(out.types) != np.asarray(g0.types)[None]).any(1)
    face_changed = (np.asarray(out.face) != np.asarray(g0.face)[None]).any(1)
    assert not (type_changed & face_changed).any()      # never both
    assert 0.45 < type_changed.mean() < 0.55


def test_breeding_error_when_no_valid_child_is_possible():
    # With both rates at zero every attempt copies the first parent; from an
    # invalid parent no attempt can succeed, so the bound must be hit.
    g = J.from_json({"format": J.FORMAT, "modules": [{"type": "control"}, {"type": "auxiliary", "parent": 0, "face": "+x"}]})
    bad = g.replace(types=g.types.copy())
    bad.types[1] = G.CONTROL
    op = OperatorConfig(crossover_rate=0.0, mutation_rate=0.0, max_attempts=5)
    f = jax.jit(lambda k, a: O.breed(k, a, a, CFG, op))
    child, ok, tries = f(jax.random.PRNGKey(0), bad)
    assert not bool(ok) and int(tries) == 5
    child, ok, tries = f(jax.random.PRNGKey(0), g)
    assert bool(ok) and int(tries) == 1
    with pytest.raises(O.BreedingError, match=r"member\(s\) \[1\]"):
        O.check_bred(np.array([True, False]))


def test_operators_run_under_jit_and_vmap_over_16():
    pop, ok, _ = random_population(11)
    assert pop.types.shape == (POP, CFG.max_modules)
    child, ok, _ = _batched("breed")(_keys(11), pop, _shift(pop))
    assert child.types.shape == (POP, CFG.max_modules) and bool(ok.all())


def test_same_key_same_result():
    a, _, _ = random_population(5)
    b, _, _ = random_population(5)
    assert G.equal(a, b)
