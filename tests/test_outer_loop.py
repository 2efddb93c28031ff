"""Outer-loop semantics on a cheap stand-in fitness (no PPO)."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from spacemod_mjx import fitness, morphology, outer_loop, selection
from spacemod_mjx import genome as G
from spacemod_mjx.config import GenomeConfig

from reference_rules import reference_valid

P, CHILDREN, N_INIT = 16, 16, 8
CFG = GenomeConfig()


def standin_scores(pop):
    """A stand-in for trained reward: thrusters, and thrust along distinct
    signed axes, help up to six; plus the real morphology terms through MA."""
    m = jax.vmap(morphology.metrics)(pop)
    axes = jnp.sum((m.q_plus > 0).astype(jnp.float32) + (m.q_minus > 0).astype(jnp.float32), axis=-1)
    thrusters = jnp.minimum(m.counts[:, G.PROPULSION], 6).astype(jnp.float32)
    reward = 15.0 * thrusters + 20.0 * axes - 100.0
    ma = fitness.assessment(m.f_s, m.f_c, m.f_m, reward)
    return outer_loop.Scores(ma, fitness.objectives(m.f_s, m.f_c, m.f_m, reward))


@functools.lru_cache(maxsize=None)
def generation_fn(algo):
    @jax.jit
    def gen(key, pop, scores):
        kids, parents, ok, groups = outer_loop.propose(key, algo, pop, scores, CHILDREN, N_INIT, CFG)
        kid_scores = standin_scores(kids)
        new_pop, new_scores, kept = outer_loop.replace(algo, pop, scores, kids, kid_scores)
        return new_pop, new_scores, kept, parents, ok, groups, kid_scores
    return gen


@functools.lru_cache(maxsize=None)
def run(algo, seed, generations=12):
    key = jax.random.PRNGKey(seed)
    key, k0 = jax.random.split(key)
    pop, ok = jax.jit(lambda k: outer_loop.initial_population(k, P, N_INIT, CFG))(k0)
    assert bool(ok.all())
    scores = standin_scores(pop)
    best = [float(scores.fitness.max())]
    for _ in range(generations):
        key, k = jax.random.split(key)
        pop, scores, kept, parents, ok, groups, _ = generation_fn(algo)(k, pop, scores)
        assert bool(ok.all())
        best.append(float(scores.fitness.max()))
    return pop, scores, best


@pytest.mark.parametrize("algo", outer_loop.ALGORITHMS)
def test_population_stays_p_and_valid(algo):
    pop, scores, best = run(algo, 0, 3)
    assert pop.types.shape == (P, CFG.max_modules) and scores.fitness.shape == (P,)
    for i in range(P):
        assert reference_valid(G.to_numpy(jax.tree_util.tree_map(lambda x: x[i], pop)))


def test_exactly_g_worst_removed_and_groups_of_four():
    pop, scores, _ = run("ega", 1, 1)
    new_pop, new_scores, kept, parents, ok, groups, kid_scores = generation_fn("ega")(
        jax.random.PRNGKey(5), pop, scores)
    pool = np.concatenate([np.asarray(scores.fitness), np.asarray(kid_scores.fitness)])
    removed = np.setdiff1d(np.arange(P + CHILDREN), np.asarray(kept))
    assert len(removed) == CHILDREN and len(np.unique(np.asarray(kept))) == P
    assert pool[removed].max() <= pool[np.asarray(kept)].min()
    g = np.asarray(groups)
    assert g.shape == (CHILDREN, 4)
    assert all(len(set(row)) == 4 for row in g)
    # Every elite is the best of its group, and parents are elites.
    f = np.asarray(scores.fitness)
    winners = g[np.arange(CHILDREN), np.argmax(f[g], axis=1)]
    assert set(np.asarray(parents)[:, 0]) <= set(winners)


def test_failed_members_never_survive_or_win():
    f = jnp.array([3.0, jnp.nan, 1.0, -jnp.inf, 2.0, 0.5])
    assert set(np.asarray(selection.survivors(f, 4)).tolist()) == {0, 2, 4, 5}
    w, g = selection.tournament(jax.random.PRNGKey(0), f, 200)
    assert not np.isin(np.asarray(w), [1, 3]).any()
    assert float(fitness.assessment(1.0, 0.2, 5.0, jnp.nan)) == -np.inf


def test_nsga2_fronts_and_crowding():
    obj = jnp.array([[1, 2], [2, 1], [0, 0], [1.5, 1.5], [0.5, 0.5], [3, 0]], jnp.float32)
    assert np.asarray(selection.pareto_ranks(obj)).tolist() == [0, 0, 2, 0, 1, 0]
    crowd = np.asarray(selection.crowding(obj, selection.pareto_ranks(obj)))
    assert np.isinf(crowd[[0, 5, 4, 2]]).all() and crowd[3] == pytest.approx(1.0) and crowd[1] == pytest.approx(1.5)
    # Keep 4 of front 0 minus its most crowded interior member... all of front 0 fits.
    assert set(np.asarray(selection.nsga2_survivors(obj, 4)).tolist()) == {0, 1, 3, 5}
    assert set(np.asarray(selection.nsga2_survivors(obj, 3)).tolist()) == {0, 5, 1}


def test_same_seed_same_run():
    a = run("ega", 3, 3)
    b = run.__wrapped__("ega", 3, 3)
    assert G.equal(a[0], b[0]) and a[2] == b[2]


def test_ega_beats_random_on_the_standin():
    ega = [run("ega", s, 20)[2][-1] for s in range(4)]
    rnd = [run("random", s, 20)[2][-1] for s in range(4)]
    assert np.mean(ega) > np.mean(rnd) + 20.0
    # And EGA's best never decreases (elitist replacement).
    assert all(np.all(np.diff(run("ega", s, 20)[2]) >= 0) for s in range(4))
