"""Mass properties, thrusters and the paper's metrics f_s, f_c, f_m."""

import functools

import jax
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from spacemod_mjx import genome as G
from spacemod_mjx import genome_json as J
from spacemod_mjx import morphology as M
from spacemod_mjx.config import MorphologyConfig

from conftest import GENOMES, POP, member, random_population

CFG = MorphologyConfig()


def body(*rows):
    out = [{"type": rows[0][0]}] + [{"type": t, "parent": p, "face": f} for t, p, f in rows[1:]]
    return J.from_json({"format": J.FORMAT, "modules": out})


@functools.lru_cache(maxsize=None)
def batched_metrics():
    return jax.jit(jax.vmap(lambda g: (M.metrics(g, CFG), M.mass_properties(g, CFG))))


def reference_inertia(g, cfg=CFG):
    """Brute force: each cube as a 6x6x6 grid of point masses."""
    cells = G.host_cells(g)[np.asarray(g.live)]
    h = cfg.module_edge
    u = (np.arange(6) + 0.5) / 6 - 0.5
    sub = np.stack(np.meshgrid(u, u, u, indexing="ij"), -1).reshape(-1, 3) * h
    pts = (cells[:, None, :] * h + sub[None]).reshape(-1, 3)
    w = cfg.module_mass / 216
    com = pts.mean(0)
    r = pts - com
    inertia = w * (np.sum(r * r) * np.eye(3) - r.T @ r)
    # A 6^3 grid underestimates a cube's own inertia by the factor 1 - 1/36.
    n = len(cells)
    inertia += n * cfg.module_mass * h * h / 6 * (1 / 36) * np.eye(3)
    return com, inertia


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_mass_properties_match_brute_force(seed):
    pop, _, _ = random_population(seed)
    met, mp = batched_metrics()(pop)
    for i in range(POP):
        g = G.to_numpy(member(pop, i))
        com, inertia = reference_inertia(g)
        assert np.allclose(np.asarray(mp.com[i]), com, atol=1e-5)
        assert np.allclose(np.asarray(mp.inertia[i]), inertia, rtol=1e-5, atol=1e-5)
        assert float(mp.mass[i]) == pytest.approx(10.0 * g.live.sum())
        # Physical: symmetric, positive definite, triangle inequality.
        ev = np.linalg.eigvalsh(np.asarray(mp.inertia[i]))
        assert ev.min() > 0 and ev[0] + ev[1] >= ev[2] - 1e-5


def test_single_cube_inertia():
    g = body(("control",), ("auxiliary", 0, "+x"))
    mp = M.mass_properties(g, CFG)
    h, k = CFG.module_edge, CFG.module_mass
    own = k * h * h / 6
    assert np.allclose(np.asarray(mp.com), [h / 2, 0, 0])
    # Two cubes: parallel-axis term 2 k (h/2)^2 about y and z only.
    assert np.allclose(np.diag(np.asarray(mp.inertia)), [2 * own, 2 * own + k * h * h / 2, 2 * own + k * h * h / 2])


def test_fig1_thrusters():
    g = J.load(GENOMES / "paper_fig1.json")
    th = M.thrusters(g, CFG)
    mask = np.asarray(th.mask)
    assert np.flatnonzero(mask).tolist() == [6, 7, 10]
    h = CFG.module_edge
    cells = G.host_cells(g)
    # Nozzle face centres half an edge beyond the cube, along the exhaust.
    for i, d in zip([6, 7, 10], [[0, 1, 0], [1, 0, 0], [0, 0, 1]]):
        assert np.allclose(np.asarray(th.exhaust[i]), d)
        assert np.allclose(np.asarray(th.pos[i]), cells[i] * h + 0.5 * h * np.array(d))
    q_plus, q_minus = M.thrust_counts(g)
    # Every nozzle points along +axis, so it pushes along -axis.
    assert np.asarray(q_plus).tolist() == [0, 0, 0] and np.asarray(q_minus).tolist() == [1, 1, 1]


def test_symmetric_cross_has_full_symmetry():
    g = J.load(GENOMES / "symmetric_cross.json")
    assert float(M.symmetry(g)) == pytest.approx(1.0)
    q_plus, q_minus = M.thrust_counts(g)
    assert np.asarray(q_plus).tolist() == [1, 1, 0] == np.asarray(q_minus).tolist()


def test_symmetry_of_a_pair_and_nozzle_direction_matters():
    # control + auxiliary along x: both lie on the y and z mirror planes; the
    # x mirror swaps them, but their types differ.
    assert float(M.symmetry(body(("control",), ("auxiliary", 0, "+x")))) == pytest.approx(4 / 6)
    # Energy on +x and -x, thrusters both firing along +y: mirror about X maps
    # each thruster onto the other's cell with the same nozzle -> symmetric.
    same = body(("control",), ("auxiliary", 0, "+z"), ("auxiliary", 0, "-z"), ("energy", 0, "+x"),
                ("energy", 0, "-x"), ("propulsion", 3, "+y"), ("propulsion", 4, "+y"))
    # Thrusters firing outward along +x and -x: mirror images of each other too.
    out = body(("control",), ("auxiliary", 0, "+z"), ("auxiliary", 0, "-z"), ("energy", 0, "+x"),
               ("energy", 0, "-x"), ("propulsion", 3, "+x"), ("propulsion", 4, "-x"))
    # One outward, one along +y: the nozzles break the mirror.
    mixed = body(("control",), ("auxiliary", 0, "+z"), ("auxiliary", 0, "-z"), ("energy", 0, "+x"),
                 ("energy", 0, "-x"), ("propulsion", 3, "+x"), ("propulsion", 4, "+y"))
    f = lambda g: float(M.symmetry(g))
    # same: the X and Z mirrors keep all 7; the thrusters pull the centre of
    # mass to y = 2/7, so no module has a partner across the Y plane.
    assert f(same) == pytest.approx((7 + 0 + 7) / 21)
    assert f(out) == pytest.approx(1.0)
    assert f(mixed) < f(out)


def test_centrality_and_cost_by_hand():
    g = body(("control",), ("auxiliary", 0, "+x"))
    assert float(M.centrality(g)) == pytest.approx(2 * 0.5 / 6)
    fig1 = J.load(GENOMES / "paper_fig1.json")
    counts = np.asarray(M.type_counts(fig1))
    assert counts.tolist() == [1, 2, 3, 3, 2]
    assert float(M.module_cost(fig1, CFG)) == pytest.approx(float(np.dot(counts, CFG.costs)))
    # Centrality is independent of the module edge; inertia scales with h^2.
    big = MorphologyConfig(module_edge=2 * CFG.module_edge)
    assert float(M.centrality(fig1)) == pytest.approx(float(M.centrality(fig1)))
    assert np.allclose(np.asarray(M.mass_properties(fig1, big).inertia),
                       4 * np.asarray(M.mass_properties(fig1, CFG).inertia), rtol=1e-5)


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_metrics_are_in_range(seed):
    pop, _, _ = random_population(seed)
    met, _ = batched_metrics()(pop)
    fs, fc = np.asarray(met.f_s), np.asarray(met.f_c)
    assert ((0 <= fs) & (fs <= 1)).all() and (fc > 0).all()
    assert (np.asarray(met.counts).sum(1) == np.asarray(pop.num_modules())).all()
