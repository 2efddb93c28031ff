"""Where an episode starts (paper section 4.1).

The evader is placed uniformly on the sphere of radius R, on a circular orbit
whose plane is uniform at random. That orbit is also the reference orbit, so
the evader starts at the reference point with zero relative state.

The pursuer starts d_p away in a uniformly random direction. Its velocity is
our choice (the paper does not give one): the drift-free relative orbit of the
Clohessy-Wiltshire equations, i.e. in the evader's rotating radial /
along-track / normal frame its relative velocity is (0, -2 n x, 0), with x its
radial offset. Without thrust it then circles the evader within about 3 d_p
instead of drifting off along-track at ~1.5 n x per second, so what a policy
must learn is the pursuit, not the rescue. ``velocity="match"`` instead gives
it the evader's inertial velocity (zero relative velocity).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from spacemod_mjx._mjx import mjx

from spacemod_mjx import attitude, orbit, physics
from spacemod_mjx.config import PhysicsConfig
from spacemod_mjx.physics import SimState

IDENTITY = jnp.array([1.0, 0.0, 0.0, 0.0])


def lvlh_frame(ref: orbit.ReferenceOrbit):
    """Radial, along-track and normal unit vectors of the reference at t = 0: [3, 3] rows."""
    return jnp.stack([ref.e1, ref.e2, jnp.cross(ref.e1, ref.e2)])


def drift_free_velocity(ref: orbit.ReferenceOrbit, rho):
    """Inertial relative velocity of the CW drift-free orbit through rho: [3] -> [3]."""
    frame = lvlh_frame(ref)
    n = ref.mean_motion
    x = jnp.dot(frame[0], rho)
    v_rot = -2.0 * n * x * frame[1]               # relative velocity seen in the rotating frame
    return v_rot + jnp.cross(n * frame[2], rho)   # plus the frame's own rotation


def initial_state(key, model: mjx.Model, phys: PhysicsConfig = PhysicsConfig(),
                  distance: float = 50_000.0, velocity: str = "drift_free", wrench=None) -> SimState:
    """A fresh episode of the robot ``model`` (its padded template): key first.
    ``wrench``: the model's :func:`physics.actuator_wrench` [6, A], if known
    (it depends on the body alone, and costs an MJX pass per actuator)."""
    k_ref, k_dir = jax.random.split(key)
    ref = orbit.random_reference_orbit(k_ref, phys.orbit_radius)
    u = jax.random.normal(k_dir, (3,))
    rho = distance * u / jnp.linalg.norm(u)
    if velocity == "drift_free":
        v = drift_free_velocity(ref, rho)
    elif velocity == "match":
        v = jnp.zeros(3)
    else:
        raise ValueError(f"velocity must be 'drift_free' or 'match', got {velocity!r}")
    state = SimState(
        steps=jnp.array(0, jnp.int32), ref=ref,
        pursuer=orbit.rel_state(rho, v), evader=orbit.rel_state(jnp.zeros(3), jnp.zeros(3)),
        q=IDENTITY, w=jnp.zeros(3), q_target=IDENTITY, impulse=jnp.array(0.0, jnp.float32),
        evader_impulse=jnp.array(0.0, jnp.float32),
        wrench=physics.actuator_wrench(model) if wrench is None else wrench,
    )
    # The body starts on its attitude target, turning with it.
    q, rate = physics.attitude_target(state, 0.0, phys)
    return state.replace(q=q, w=attitude.mv(attitude.quat_to_mat(q).T, rate))
