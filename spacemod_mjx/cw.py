"""Clohessy-Wiltshire relative motion about a circular orbit, in closed form.

Coordinates are the reference point's local frame (``orbit.lvlh``): x radial,
y along-track, z orbit normal, velocities as seen in that turning frame. The
linearisation is good to ~|rho| / R in the state transition (under 1% at
50 km), enough for the reference law's plan, which it re-makes every step.
It is not enough for predicting a miss: an intercept it plans from 50 km
passes 1-3.6 km wide, so the observation and the reward use
``orbit.coast_closest_point`` instead. The simulation itself integrates the
full differential gravity.
"""

from __future__ import annotations

import jax.numpy as jnp


def transition(n, t):
    """The position rows of the CW state-transition matrix: (phi_rr, phi_rv), [3, 3] each.

    n: [] mean motion, rad/s; t: [] s. x(t) = phi_rr x0 + phi_rv xdot0.
    """
    nt = n * t
    c, s = jnp.cos(nt), jnp.sin(nt)
    zero = jnp.zeros_like(nt)
    one = jnp.ones_like(nt)
    phi_rr = jnp.stack([jnp.stack([4 - 3 * c, zero, zero]), jnp.stack([6 * (s - nt), one, zero]),
                        jnp.stack([zero, zero, c])])
    phi_rv = jnp.stack([jnp.stack([s / n, 2 * (1 - c) / n, zero]),
                        jnp.stack([2 * (c - 1) / n, (4 * s - 3 * nt) / n, zero]),
                        jnp.stack([zero, zero, s / n])])
    return phi_rr, phi_rv


def required_velocity(x, n, time_to_go):
    """Relative velocity [3] that carries x [3] (m) to the origin after time_to_go (s)."""
    phi_rr, phi_rv = transition(n, time_to_go)
    return jnp.linalg.solve(phi_rv, -phi_rr @ x)


def closest_point(x, xdot, n, horizon: float, samples: int):
    """Where free motion passes closest to the origin within ``horizon`` s.

    x, xdot: [3] relative position (m) and velocity (m/s). The free trajectory
    is sampled at ``samples`` (static) evenly spaced times from 0 to horizon.
    Returns (distance [] m, time [] s, position [3] m there): the "zero-effort
    miss" of guidance texts.
    """
    ts = jnp.linspace(0.0, horizon, samples)
    nt = n * ts
    c, s = jnp.cos(nt), jnp.sin(nt)
    px = (4 - 3 * c) * x[0] + s / n * xdot[0] + 2 * (1 - c) / n * xdot[1]
    py = 6 * (s - nt) * x[0] + x[1] - 2 * (1 - c) / n * xdot[0] + (4 * s - 3 * nt) / n * xdot[1]
    pz = c * x[2] + s / n * xdot[2]
    d2 = px * px + py * py + pz * pz
    i = jnp.argmin(d2)
    return jnp.sqrt(d2[i]), ts[i], jnp.stack([px[i], py[i], pz[i]])


def closest_approach(x, xdot, n, horizon: float, samples: int):
    """Smallest distance [] m to the origin over the next ``horizon`` s of free motion."""
    return closest_point(x, xdot, n, horizon, samples)[0]
