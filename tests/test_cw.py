"""Clohessy-Wiltshire closed forms against a numerical solution of the CW equations."""

import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

from spacemod_mjx import cw

N = 1.0831e-3  # rad/s, about the mean motion at R = 6,971 km


def _cw_ode(_, s):
    x, y, z, vx, vy, vz = s
    return [vx, vy, vz, 3 * N * N * x + 2 * N * vy, -2 * N * vx, -N * N * z]


def _numeric(x0, v0, t):
    sol = solve_ivp(_cw_ode, (0, t), np.concatenate([x0, v0]), rtol=1e-12, atol=1e-9)
    return sol.y[:3, -1]


def test_transition_matches_the_cw_equations():
    rng = np.random.default_rng(0)
    for _ in range(4):
        x0, v0, t = rng.normal(size=3) * 3e4, rng.normal(size=3) * 30, rng.uniform(100, 6000)
        phi_rr, phi_rv = (np.asarray(m, np.float64) for m in cw.transition(jnp.float32(N), jnp.float32(t)))
        want = _numeric(x0, v0, t)
        assert np.linalg.norm(phi_rr @ x0 + phi_rv @ v0 - want) < 1e-5 * np.linalg.norm(want) + 1e-2


def test_required_velocity_reaches_the_origin():
    x0 = np.array([20e3, -35e3, 10e3])
    v = np.asarray(cw.required_velocity(jnp.asarray(x0, jnp.float32), jnp.float32(N), jnp.float32(3000.0)))
    assert np.linalg.norm(_numeric(x0, v.astype(np.float64), 3000.0)) < 5.0  # m, float32 solve of a 50 km problem


def test_closest_approach_against_dense_sampling():
    rng = np.random.default_rng(1)
    f = jax.jit(lambda x, v: cw.closest_approach(x, v, jnp.float32(N), 6000.0, 241))
    for _ in range(4):
        x0, v0 = rng.normal(size=3) * 2e4, rng.normal(size=3) * 20
        ts = np.linspace(0, 6000, 6001)
        dense = min(np.linalg.norm(np.asarray(cw.transition(N, t)[0]) @ x0 + np.asarray(cw.transition(N, t)[1]) @ v0)
                    for t in ts[::10])
        got = float(f(jnp.asarray(x0, jnp.float32), jnp.asarray(v0, jnp.float32)))
        assert dense - 1.0 <= got <= dense + 25.0 * np.linalg.norm(v0) + 50.0
    # On a collision course the predicted miss is the sampling resolution, not the range.
    x0 = np.array([0.0, 10e3, 0.0])
    v = np.asarray(cw.required_velocity(jnp.asarray(x0, jnp.float32), jnp.float32(N), jnp.float32(2000.0)))
    assert float(f(jnp.asarray(x0, jnp.float32), jnp.asarray(v))) < 100.0
