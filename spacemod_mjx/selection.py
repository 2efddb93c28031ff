"""Selection for the outer loop, as pure JAX functions over a population.

Fitness arrays are float32 [N] with -inf for failed individuals, which never
win a tournament and are removed first. Every function takes its key first.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def sanitize(fitness):
    """NaN (a failed training) -> -inf, so it sorts last and never wins: [N] -> [N]."""
    return jnp.where(jnp.isnan(fitness), -jnp.inf, fitness)


def tournament(key, fitness, rounds: int, group: int = 4):
    """``rounds`` tournaments, each over ``group`` distinct random members.

    fitness: [N]. Returns (winners int32 [rounds], groups int32 [rounds, group]).
    A tie goes to the member drawn first in the group.
    """
    n = fitness.shape[0]
    keys = jax.random.split(key, rounds)
    groups = jax.vmap(lambda k: jax.random.choice(k, n, (group,), replace=False))(keys)
    best = jnp.argmax(sanitize(fitness)[groups], axis=1)
    return jnp.take_along_axis(groups, best[:, None], axis=1)[:, 0].astype(jnp.int32), groups.astype(jnp.int32)


def pair_elites(key, elites):
    """Mates for each elite: elite i breeds with another random elite: [G] -> ([G], [G])."""
    g = elites.shape[0]
    shift = jax.random.randint(key, (g,), 1, jnp.maximum(g, 2))
    return elites, elites[(jnp.arange(g) + shift) % g]


def random_pairs(key, n: int, count: int):
    """``count`` (parent1, parent2) pairs drawn uniformly, parents distinct when n > 1."""
    k1, k2 = jax.random.split(key)
    p1 = jax.random.randint(k1, (count,), 0, n)
    p2 = (p1 + jax.random.randint(k2, (count,), 1, jnp.maximum(n, 2))) % n
    return p1.astype(jnp.int32), p2.astype(jnp.int32)


def survivors(fitness, keep: int):
    """Indices of the ``keep`` best of a merged pool: [N] -> int32 [keep].

    Removes exactly N - keep members, the worst; a stable sort keeps the
    earlier member (the parent) on ties.
    """
    order = jnp.argsort(-sanitize(fitness), stable=True)
    return order[:keep].astype(jnp.int32)


# ----------------------------------------------------------------------------
# NSGA-II (Deb et al. 2002)
# ----------------------------------------------------------------------------

def dominates(objectives):
    """d[i, j]: i Pareto-dominates j (every objective >=, one >). objectives: [N, K] maximised."""
    ge = jnp.all(objectives[:, None, :] >= objectives[None, :, :], axis=-1)
    gt = jnp.any(objectives[:, None, :] > objectives[None, :, :], axis=-1)
    return ge & gt


def pareto_ranks(objectives):
    """Non-dominated front of each member, 0 the best: [N, K] -> int32 [N].

    Rows with a non-finite objective are put after every finite front.
    """
    n = objectives.shape[0]
    finite = jnp.all(jnp.isfinite(objectives), axis=-1)
    dom = dominates(jnp.where(finite[:, None], objectives, 0.0)) & finite[:, None] & finite[None, :]

    def peel(carry, _):
        rank, remaining, r = carry
        dominated = jnp.any(dom & remaining[:, None], axis=0)
        front = remaining & ~dominated
        return (jnp.where(front, r, rank), remaining & ~front, r + 1), None

    init = (jnp.full((n,), n, jnp.int32), finite, jnp.int32(0))
    (rank, _, _), _ = jax.lax.scan(peel, init, None, length=n)
    return rank


def crowding(objectives, ranks):
    """Crowding distance within each front (boundary members get +inf): [N, K], [N] -> [N]."""
    n, k = objectives.shape
    objectives = jnp.where(jnp.isfinite(objectives), objectives, 0.0)
    total = jnp.zeros((n,))
    for j in range(k):
        col = objectives[:, j]
        order = jnp.lexsort((col, ranks))           # by front, then by objective
        sorted_rank, sorted_col = ranks[order], col[order]
        prev_same = jnp.concatenate([jnp.array([False]), sorted_rank[1:] == sorted_rank[:-1]])
        next_same = jnp.concatenate([sorted_rank[:-1] == sorted_rank[1:], jnp.array([False])])
        lo = jnp.concatenate([sorted_col[:1], sorted_col[:-1]])
        hi = jnp.concatenate([sorted_col[1:], sorted_col[-1:]])
        front_min = jax.ops.segment_min(sorted_col, sorted_rank, num_segments=n + 1)
        front_max = jax.ops.segment_max(sorted_col, sorted_rank, num_segments=n + 1)
        width = jnp.maximum(front_max[sorted_rank] - front_min[sorted_rank], 1e-12)
        d = jnp.where(prev_same & next_same, (hi - lo) / width, jnp.inf)
        total = total + jnp.zeros((n,)).at[order].set(d)
    return total


def nsga2_survivors(objectives, keep: int):
    """The ``keep`` best by (front, -crowding): [N, K] -> int32 [keep]."""
    ranks = pareto_ranks(objectives)
    crowd = crowding(objectives, ranks)
    order = jnp.lexsort((-crowd, ranks))
    return order[:keep].astype(jnp.int32)


def nsga2_tournament(key, objectives, rounds: int):
    """Binary tournaments on (front, crowding): int32 [rounds] winners."""
    ranks = pareto_ranks(objectives)
    crowd = crowding(objectives, ranks)
    n = objectives.shape[0]
    a, b = random_pairs(key, n, rounds)
    a_wins = (ranks[a] < ranks[b]) | ((ranks[a] == ranks[b]) & (crowd[a] >= crowd[b]))
    return jnp.where(a_wins, a, b)
