"""The unrolled loops a GPU compiles compute what the rolled CPU loops do.

CI has no GPU, so the unrolled form is forced here on the CPU."""

import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import attitude, loops, orbit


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
