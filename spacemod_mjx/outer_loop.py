"""One generation of the outer loop (paper Algorithm 1 and its baselines), in JAX.

A generation is two pure functions around the expensive evaluation:

1. ``propose(key, algo, population, scores)`` makes G children and records
   their parents;
2. the children are trained and scored elsewhere (the inner loop);
3. ``replace(algo, population, scores, children, child_scores)`` merges the
   pool and keeps P.

Algorithms:
- ``ega`` (the paper's): G tournaments over random groups of 4 give G elites;
  each elite breeds with another elite (crossover 0.8, one mutation 0.5).
- ``ga``: every parent is drawn uniformly from the population, no tournament.
- ``random``: G fresh random genomes of n_init modules, no parents.
- ``nsga2``: parents by binary tournament on (Pareto front, crowding) of the
  objectives (F, -f_m, f_s, -f_c), survivors by the same order.
For ega, ga and random the pool keeps its P best by MA: exactly G are removed.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from spacemod_mjx import genome as G
from spacemod_mjx import operators, selection
from spacemod_mjx.config import ALGORITHMS, GenomeConfig, OperatorConfig

NO_PARENT = -1


@struct.dataclass
class Scores:
    """What selection sees of each member: fitness [N] (MA, -inf if failed) and
    objectives [N, 4] (for nsga2)."""

    fitness: jax.Array
    objectives: jax.Array


def _take(tree, idx):
    return jax.tree_util.tree_map(lambda x: x[idx], tree)


def _concat(a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.concatenate([x, y]), a, b)


def initial_population(key, size: int, n_init: int, cfg: GenomeConfig = GenomeConfig()):
    """P random genomes of n_init modules. Returns (Genome [P], ok [P])."""
    return jax.vmap(lambda k: operators.random_genome(k, n_init, cfg))(jax.random.split(key, size))


def propose(key, algo: str, population: G.Genome, scores: Scores, children: int, n_init: int,
            cfg: GenomeConfig = GenomeConfig(), op: OperatorConfig = OperatorConfig(), group: int = 4):
    """G children of the population. ``algo`` is static.

    Returns (children Genome [G], parents int32 [G, 2] (NO_PARENT for random),
    ok bool [G], tournament groups int32 [G, group] or None).
    """
    k_sel, k_pair, k_breed = jax.random.split(key, 3)
    size = population.types.shape[0]
    groups = None
    if algo == "random":
        kids, ok = jax.vmap(lambda k: operators.random_genome(k, n_init, cfg))(jax.random.split(k_breed, children))
        return kids, jnp.full((children, 2), NO_PARENT, jnp.int32), ok, None
    if algo == "ega":
        elites, groups = selection.tournament(k_sel, scores.fitness, children, group)
        p1, p2 = selection.pair_elites(k_pair, elites)
    elif algo == "ga":
        p1, p2 = selection.random_pairs(k_sel, size, children)
    elif algo == "nsga2":
        p1 = selection.nsga2_tournament(k_sel, scores.objectives, children)
        p2 = selection.nsga2_tournament(k_pair, scores.objectives, children)
        p2 = jnp.where(p2 == p1, (p1 + 1) % size, p2)
    else:
        raise ValueError(f"unknown algorithm {algo!r} (expected one of {', '.join(ALGORITHMS)})")
    kids, ok, _ = jax.vmap(lambda k, a, b: operators.breed(k, a, b, cfg, op))(
        jax.random.split(k_breed, children), _take(population, p1), _take(population, p2))
    return kids, jnp.stack([p1, p2], axis=1), ok, groups


def replace(algo: str, population: G.Genome, scores: Scores, children: G.Genome, child_scores: Scores):
    """Merge parents and children and keep P. Returns (population, scores, kept int32 [P]).

    ``kept`` indexes the merged pool: < P is an old member, >= P a child.
    """
    size = population.types.shape[0]
    pool = _concat(population, children)
    pool_scores = Scores(jnp.concatenate([scores.fitness, child_scores.fitness]),
                         jnp.concatenate([scores.objectives, child_scores.objectives]))
    if algo == "nsga2":
        kept = selection.nsga2_survivors(pool_scores.objectives, size)
    else:
        kept = selection.survivors(pool_scores.fitness, size)
    return _take(pool, kept), _take(pool_scores, kept), kept
