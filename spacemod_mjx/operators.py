"""Variation operators on the array genome (paper section 3.1), in pure JAX.

Every function takes a PRNG key first, works on one genome, and is meant to be
vmapped over a population under one ``jit``. Operators that can fail return a
flag instead of raising, since a traced function cannot raise; the host
wrappers at the bottom turn a failed flag into :class:`BreedingError`.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import genome as G
from spacemod_mjx.config import GenomeConfig, OperatorConfig

_NEG_INF = -jnp.inf


class BreedingError(RuntimeError):
    """The bounded number of attempts produced no valid genome."""


def _tree_where(cond, a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.where(cond, x, y), a, b)


def _pick(key, mask):
    """Uniform index among the True entries of a bool [K] mask (arbitrary if none)."""
    return jax.random.categorical(key, jnp.where(mask, 0.0, _NEG_INF))


def _as_jax(g: G.Genome) -> G.Genome:
    return jax.tree_util.tree_map(jnp.asarray, g)


def descendants(g: G.Genome, root) -> jax.Array:
    """Slots in the subtree under ``root``, itself included: bool [M]."""
    g = _as_jax(g)
    m = g.types.shape[0]

    def mark(acc, i):
        inside = g.live[i] & ((i == root) | ((g.parent[i] >= 0) & acc[jnp.clip(g.parent[i], 0, m - 1)]))
        return acc.at[i].set(inside), None

    out, _ = jax.lax.scan(mark, jnp.zeros((m,), bool), jnp.arange(m))
    return out


# ----------------------------------------------------------------------------
# Random genomes
# ----------------------------------------------------------------------------

def _grow_once(key, n, cfg: GenomeConfig):
    """Grow a tree of ``n`` modules one module at a time.

    Each new module first draws its type uniformly among the types that can be
    placed somewhere, then a (parent, face) slot uniformly among the free slots
    that keep every rule, so all shapes, sizes and type mixes the rules allow
    have a chance. The last module is forced to be auxiliary if none exists yet
    (rule 2). Returns (genome, ok); ok is False if growth got stuck.
    """
    m = cfg.max_modules
    dirs = jnp.asarray(G.FACE_DIRS)
    idx = jnp.arange(m)
    g = _as_jax(G.from_lists([G.CONTROL], [-1], [-1], m))

    def add(carry, inp):
        g, cells, ok = carry
        i, k = inp
        k_type, k_slot = jax.random.split(k)
        live, types = g.live, g.types
        new_cell = cells[:, None, :] + dirs[None, :, :]                       # [M, 6, 3]
        hits = lambda pts, who: jnp.any(
            who[None, None, :] & jnp.all(pts[:, :, None, :] == cells[None, None, :, :], axis=-1), axis=-1)
        occupied = hits(new_cell, live)
        nozzle = live & (types == G.PROPULSION)
        front = cells + dirs[jnp.clip(g.face, 0, 5)]
        in_plume = jnp.any(nozzle[None, None, :] & jnp.all(
            new_cell[:, :, None, :] == front[None, None, :, :], axis=-1), axis=-1)
        back = (jnp.arange(6)[None, :] == (g.face[:, None] ^ 1)) & (idx[:, None] > 0)
        base = live[:, None] & (types[:, None] != G.PROPULSION) & ~occupied & ~back
        if cfg.plume_rule:
            base = base & ~in_plume
        has_prop = jnp.any(nozzle[None, :] & (g.parent[None, :] == idx[:, None]), axis=1)
        prop_ok = base & (types[:, None] == G.ENERGY) & ~has_prop[:, None]
        if cfg.plume_rule:
            prop_ok = prop_ok & ~hits(new_cell + dirs[None, :, :], live)

        any_base, any_prop = jnp.any(base), jnp.any(prop_ok)
        choices = jnp.array([G.AUXILIARY, G.ENERGY, G.PROPULSION, G.CONNECTOR])
        feasible = jnp.array([any_base, any_base, any_prop, any_base])
        need_aux = (i == n - 1) & ~jnp.any(live & (types == G.AUXILIARY))
        feasible = feasible & (~need_aux | (choices == G.AUXILIARY))
        t = choices[_pick(k_type, feasible)]
        slots = jnp.where(t == G.PROPULSION, prop_ok, base)
        flat = _pick(k_slot, slots.reshape(-1))
        p, f = flat // 6, flat % 6

        active = i < n
        step_ok = jnp.any(feasible) & jnp.any(slots)
        set_at = lambda arr, val: jnp.where(active, arr.at[i].set(val), arr)
        g = G.Genome(types=set_at(g.types, t), parent=set_at(g.parent, p),
                     face=set_at(g.face, f), live=set_at(g.live, True))
        cells = set_at(cells, new_cell[p, f])
        return (g, cells, ok & (step_ok | ~active)), None

    keys = jax.random.split(key, m - 1)
    (g, _, ok), _ = jax.lax.scan(add, (g, jnp.zeros((m, 3), jnp.int32), jnp.array(True)),
                                 (jnp.arange(1, m), keys))
    return g, ok & (n >= 2) & (n <= m)


def random_genome(key, n, cfg: GenomeConfig = GenomeConfig(), max_attempts: int = 64):
    """A random valid genome of ``n`` modules (2 <= n <= max_modules).

    Returns (genome, ok): ok is False only if ``max_attempts`` growths all got
    stuck, which needs a body boxed in by its own nozzles, or all broke a
    rule that growth does not steer by: rule 9 (``cfg.require_propulsion``),
    which no body of fewer than 4 modules can keep.
    """
    def cond(c):
        _, ok, tries, _ = c
        return ~ok & (tries < max_attempts)

    def body(c):
        _, _, tries, k = c
        k, sub = jax.random.split(k)
        g, ok = _grow_once(sub, n, cfg)
        return g, ok & G.is_valid(g, cfg), tries + 1, k

    g0 = _as_jax(G.blank(cfg.max_modules))
    g, ok, _, _ = jax.lax.while_loop(cond, body, (g0, jnp.array(False), jnp.array(0), key))
    return g, ok


@functools.partial(jax.jit, static_argnames="cfg")
def random_genomes(keys, sizes, cfg: GenomeConfig = GenomeConfig()):
    """:func:`random_genome` for keys [P, 2] and module counts int [P]:
    (Genome [P], ok [P]). The counts are traced, so one program serves any mix."""
    return jax.vmap(lambda k, n: random_genome(k, n, cfg))(keys, sizes)


# ----------------------------------------------------------------------------
# Crossover and mutation
# ----------------------------------------------------------------------------

def crossover(key, g1: G.Genome, g2: G.Genome) -> G.Genome:
    """Subtree crossover: g1 with the subtree at a random non-root node replaced
    by g2's subtree at a random non-root node, attached where the old one was.

    The child may break rules (or overflow the slots, which leaves it
    malformed); ``breed`` checks and retries. A parent with only a root is
    returned unchanged.
    """
    g1, g2 = _as_jax(g1), _as_jax(g2)
    m = g1.types.shape[0]
    idx = jnp.arange(m)
    ka, kb = jax.random.split(key)
    a = _pick(ka, g1.live & (idx > 0))
    b = _pick(kb, g2.live & (idx > 0))

    keep = g1.live & ~descendants(g1, a)
    sub = descendants(g2, b)
    n_keep = jnp.sum(keep)
    total = n_keep + jnp.sum(sub)
    new1 = jnp.cumsum(keep) - 1
    new2 = n_keep + jnp.cumsum(sub) - 1
    at_parent = new1[jnp.clip(g1.parent[a], 0, m - 1)]

    dest = jnp.concatenate([jnp.where(keep, new1, 2 * m), jnp.where(sub, new2, 2 * m)])
    types = jnp.concatenate([g1.types, g2.types])
    parent = jnp.concatenate([
        jnp.where(g1.parent >= 0, new1[jnp.clip(g1.parent, 0, m - 1)], -1),
        jnp.where(idx == b, at_parent, new2[jnp.clip(g2.parent, 0, m - 1)]),
    ])
    face = jnp.concatenate([g1.face, jnp.where(idx == b, g1.face[a], g2.face)])
    blank = jnp.full((m,), -1, jnp.int32)
    child = G.Genome(
        types=blank.at[dest].set(types, mode="drop"),
        parent=blank.at[dest].set(parent, mode="drop"),
        face=blank.at[dest].set(face, mode="drop"),
        live=idx < jnp.minimum(total, m),
    )
    # Overflow: mark the child malformed so that no rule check can pass it.
    child = child.replace(live=jnp.where(total > m, child.live.at[0].set(False), child.live))
    possible = (jnp.sum(g1.live) > 1) & (jnp.sum(g2.live) > 1)
    return _tree_where(possible, child, g1)


def mutate_function(key, g: G.Genome) -> G.Genome:
    """A random non-root module gets a different non-control type."""
    g = _as_jax(g)
    m = g.types.shape[0]
    kv, kt = jax.random.split(key)
    v = _pick(kv, g.live & (jnp.arange(m) > 0))
    choices = jnp.arange(1, G.N_TYPES)
    t = choices[_pick(kt, choices != g.types[v])]
    return _tree_where(jnp.sum(g.live) > 1, g.replace(types=g.types.at[v].set(t)), g)


def mutate_connection(key, g: G.Genome) -> G.Genome:
    """A random non-root module moves to a different face of its parent; its
    subtree moves with it, since cells follow from faces."""
    g = _as_jax(g)
    m = g.types.shape[0]
    kv, kf = jax.random.split(key)
    v = _pick(kv, g.live & (jnp.arange(m) > 0))
    f = _pick(kf, jnp.arange(6) != g.face[v])
    return _tree_where(jnp.sum(g.live) > 1, g.replace(face=g.face.at[v].set(f)), g)


def mutate(key, g: G.Genome) -> G.Genome:
    """Exactly one of the two mutations, with equal chance."""
    kw, km = jax.random.split(key)
    use_function = jax.random.bernoulli(kw)
    return _tree_where(use_function, mutate_function(km, g), mutate_connection(km, g))


def vary(key, g1: G.Genome, g2: G.Genome, op: OperatorConfig = OperatorConfig()) -> G.Genome:
    """One attempt: crossover with rate r_c, then one mutation with rate r_m."""
    kx, kc, km, kmut = jax.random.split(key, 4)
    child = _tree_where(jax.random.uniform(kx) < op.crossover_rate, crossover(kc, g1, g2), _as_jax(g1))
    return _tree_where(jax.random.uniform(km) < op.mutation_rate, mutate(kmut, child), child)


def breed(key, g1: G.Genome, g2: G.Genome, cfg: GenomeConfig = GenomeConfig(),
          op: OperatorConfig = OperatorConfig()):
    """Vary until valid, from the same two parents, at most ``op.max_attempts`` times.

    Returns (child, ok, attempts): ok is bool [], attempts int32 [].
    """
    def cond(c):
        _, ok, tries, _ = c
        return ~ok & (tries < op.max_attempts)

    def body(c):
        _, _, tries, k = c
        k, sub = jax.random.split(k)
        child = vary(sub, g1, g2, op)
        return child, G.is_valid(child, cfg), tries + 1, k

    child, ok, tries, _ = jax.lax.while_loop(
        cond, body, (_as_jax(g1), jnp.array(False), jnp.array(0, jnp.int32), key))
    return child, ok, tries


# ----------------------------------------------------------------------------
# Host wrappers
# ----------------------------------------------------------------------------

def check_bred(ok, what: str = "breed") -> None:
    """Raise BreedingError naming the population members that failed."""
    ok = np.atleast_1d(np.asarray(ok))
    if not ok.all():
        bad = np.flatnonzero(~ok).tolist()
        raise BreedingError(f"{what}: no valid genome within the attempt bound for member(s) {bad}")
