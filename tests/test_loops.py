"""The unrolled loops a GPU compiles compute what the rolled CPU loops do.

CI has no GPU, so the unrolled form is forced here on the CPU."""

import jax
import jax.numpy as jnp
import numpy as np

import test_physics
from spacemod_mjx import attitude, benchmarks, loops, orbit, physics, scenario
from spacemod_mjx.config import PhysicsConfig


def _both(monkeypatch, fn, *args):
    rolled = jax.jit(lambda *a: fn(*a))(*args)
    monkeypatch.setattr(loops, "unrolled", lambda: True)
    # A fresh function object, so that jit traces again instead of reusing
    # the rolled program from its cache.
    unrolled = jax.jit(lambda *a: fn(*a))(*args)
    monkeypatch.undo()
    return rolled, unrolled


def test_unrolled_rotation_matches_rolled(monkeypatch):
    inertia = jnp.array([[9.0, 0.5, 0.2], [0.5, 11.0, 0.1], [0.2, 0.1, 15.0]])
    moments, axes = attitude.principal_frame(inertia)
    q0 = jnp.array([0.9, 0.1, -0.3, 0.2]) / jnp.linalg.norm(jnp.array([0.9, 0.1, -0.3, 0.2]))

    def run(q, w, tau):
        return attitude.rotation_step(q, w, tau, moments, axes, 0.5, 4)

    rolled, unrolled = _both(monkeypatch, run, q0, jnp.array([15.0, 3.0, 1.0]), jnp.array([0.4, -0.2, 0.1]))
    for a, b in zip(rolled, unrolled):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-5)
    assert not np.allclose(np.asarray(rolled[0]), np.asarray(q0), atol=1e-2)   # it did turn


def test_unrolled_coast_prediction_matches_rolled(monkeypatch):
    ref = orbit.reference_orbit_from_point(np.array([1.0, 0.2, 0.1]), np.array([0.0, 1.0, 0.3]))
    a = orbit.rel_state(np.array([3e4, -2e4, 1e4]), np.array([-8.0, 4.0, -1.5]))
    b = orbit.rel_state(np.zeros(3), np.zeros(3))

    def run(ref, a, b):
        return orbit.coast_closest_point(ref, 300.0, a, b, 6_000.0, 21)

    rolled, unrolled = _both(monkeypatch, run, ref, a, b)
    d, t, p = (np.asarray(x) for x in rolled)
    assert d < 3e4 and 0.0 < t < 6_000.0
    np.testing.assert_allclose(np.asarray(unrolled[0]), d, rtol=1e-5, atol=1e-2)
    np.testing.assert_allclose(np.asarray(unrolled[1]), t, rtol=1e-5, atol=1e-2)
    np.testing.assert_allclose(np.asarray(unrolled[2]), p, rtol=1e-5, atol=1e-2)


def test_unrolled_control_step_matches_rolled(monkeypatch):
    """A whole control step (burn and coast, a fleeing evader) of three
    bodies, one of them lopsided and tumbling at 0.7 rad/s: the GPU's form of
    the step (unrolled, its small products written per component, ``vec``)
    is the CPU's to float32 round-off. One step, because the tumbling body
    turns round-off in its attitude (1e-6 rad) into millimetres within two.
    At the default substep_unroll (5), the form a GPU runs; this program
    compiles in about 73 s on a 2-core CPU, against 40 s at 1."""
    model, in_axes, body, _ = test_physics.bodies()
    phys = PhysicsConfig()

    def one(key, m, b):
        state = scenario.initial_state(key, m, phys)
        return physics.control_step(b, phys, True, state, jnp.array([0.7, -0.4, 0.2]))

    run = lambda keys, m, b: jax.vmap(one, in_axes=(0, in_axes, 0))(keys, m, b)
    rolled, unrolled = _both(monkeypatch, run, jax.random.split(jax.random.PRNGKey(3), 3), model, body)
    (s0, i0), (s1, i1) = rolled, unrolled
    whole = lambda hi, lo: np.asarray(hi, np.float64) + np.asarray(lo, np.float64)
    for who in ("pursuer", "evader"):
        a, b = getattr(s0, who), getattr(s1, who)
        np.testing.assert_allclose(whole(a.rho, a.rho_c), whole(b.rho, b.rho_c), rtol=0, atol=5e-3)
        np.testing.assert_allclose(whole(a.v, a.v_c), whole(b.v, b.v_c), rtol=0, atol=1e-5)
    np.testing.assert_allclose(np.asarray(s0.q), np.asarray(s1.q), atol=1e-5)
    np.testing.assert_allclose(np.asarray(s0.w), np.asarray(s1.w), atol=1e-5)
    np.testing.assert_allclose(np.asarray(s0.impulse), np.asarray(s1.impulse), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(i0.distance), np.asarray(i1.distance), rtol=0, atol=5e-3)
    assert float(np.asarray(i0.max_rate)[0]) > 0.5                  # the lopsided one tumbles
    assert float(np.asarray(s0.impulse)[1]) > 0.0                   # the cross burned


def test_unrolled_control_step_has_no_dot_scatter_or_gather():
    """Where a GPU compiles the step, its small products are additions
    (``vec``): a dot_general, a scatter or a gather would end a fused kernel
    in every substep (scripts/step_ops.py counts them all)."""
    model, in_axes, body, _ = test_physics.bodies()
    ops = benchmarks.step_operations(model, in_axes, body, PhysicsConfig())
    assert ops["cosine"] > 0                                         # the step is there
    assert {k: ops[k] for k in ("dot", "scatter", "gather")} == {"dot": 0, "scatter": 0, "gather": 0}
    assert ops["reduce"] <= 8                                        # the step's summaries only
