"""Hand-made pursuit laws, re-planned every control step.

Both ride the free relative-orbit motion instead of fighting the differential
gravity, which a straight line-of-sight law would pay for at ~0.06 m/s^2 at
50 km, more delta-v than any tank holds. They show that the task can be solved
with the paper's fuel and time, and they are the baselines a learned policy is
measured against.

- ``"coast"`` (the default): while the pursuer's coast under the full gravity
  would pass the evader more than ``miss_tolerance`` away, burn the smallest
  velocity change that puts that coast through the evader at some time at
  least ``min_time_to_go`` ahead (:func:`velocity_to_gain_on_track`); else
  coast. An intercept, not a rendezvous: it never pays to stop.
- ``"cw"``: burn toward the relative velocity that the Clohessy-Wiltshire
  equations say carries the pursuer onto the evader at a planned arrival time
  (:func:`velocity_to_gain`). The linear solution misses its arrival by
  kilometres from 50 km, so it keeps correcting and spends nearly the tank.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from spacemod_mjx import attitude, cw, orbit, physics


GUIDANCE = ("coast", "cw")


@dataclasses.dataclass(frozen=True)
class ReferenceConfig:
    guidance: str = "coast"
    """One of :data:`GUIDANCE` (module docstring). The plans an observation
    carries (:data:`PLANS`) read only the CW fields below."""
    miss_tolerance: float = 500.0
    """m; "coast" burns only while the predicted closest approach is farther
    than this (half the capture shell's outer radius, as a margin for the
    finite burns and the evader's flight)."""
    arrival: float = 4_200.0
    """s after the start at which the first plan arrives (about half an orbit,
    where a CW transfer is cheapest for this geometry)."""
    min_time_to_go: float = 600.0
    """s; the plan never aims closer in time than this, so late re-plans stay gentle."""
    deadband: float = 0.2
    """m/s; smaller velocity corrections are skipped to save fuel."""
    epochs: tuple[float, ...] = ()
    """s after the start. Empty: the plan arrives at ``arrival``. Otherwise
    at whichever of these epochs needs the least delta-v now."""

    def __post_init__(self):
        if self.guidance not in GUIDANCE:
            raise ValueError(f"guidance must be one of {', '.join(GUIDANCE)}, not {self.guidance!r}")


# The CW plans an observation can carry (TaskConfig.plan).
PLANS = {"fixed": ReferenceConfig(guidance="cw"),
         "cheapest": ReferenceConfig(guidance="cw", epochs=tuple(1_800.0 + 600.0 * i for i in range(10)))}


def velocity_to_gain(sim: physics.SimState, phys, cfg: ReferenceConfig = ReferenceConfig(guidance="cw")):
    """The velocity change [3] m/s, local frame, that puts the pursuer on a CW
    transfer meeting the evader ``cfg.arrival`` s after the start, or at the
    cheapest of ``cfg.epochs`` (never less than ``cfg.min_time_to_go`` ahead)."""
    t = sim.steps.astype(jnp.float32) * phys.control_interval
    x, x_dot = physics.local_relative_state(sim, phys)
    if not cfg.epochs:
        # Kept apart from the search below so the law and FEEnv's plan round as measured.
        time_to_go = jnp.maximum(cfg.arrival - t, cfg.min_time_to_go)
        return cw.required_velocity(x, sim.ref.mean_motion, time_to_go) - x_dot
    time_to_go = jnp.maximum(jnp.asarray(cfg.epochs, jnp.float32) - t, cfg.min_time_to_go)
    dv = jax.vmap(lambda T: cw.required_velocity(x, sim.ref.mean_motion, T) - x_dot)(time_to_go)
    return dv[jnp.argmin(jnp.sum(dv * dv, -1))]


def velocity_to_gain_on_track(sim: physics.SimState, phys, track, dt: float,
                              min_time_to_go: float = ReferenceConfig.min_time_to_go):
    """The smallest velocity change [3] m/s, local frame, that puts the
    pursuer on a course through the evader at any sample time of its coast
    at least ``min_time_to_go`` ahead.

    track: [S, 3] m, pursuer minus evader while both coast, ECI axes, ``dt`` s
    apart from now (``orbit.coast_track``: the full differential gravity).
    For the coasting miss z(T) at time T ahead, the velocity change that
    removes it is -phi_rv(T)^-1 z(T), with phi_rv the Clohessy-Wiltshire
    sensitivity of the position at T to a velocity change now. Only that
    sensitivity is linearised, not the 50 km offset, so where the CW plan of
    :func:`velocity_to_gain` misses its arrival by kilometres this one
    misses by hundreds of metres; and as the arrival is free rather than on
    a grid of epochs, a pursuer already on a near-intercept course is asked
    for the small correction that course needs. Times where phi_rv is
    singular (whole orbits; half orbits out of plane) ask for an infinite
    change and are never chosen.
    """
    t = sim.steps.astype(jnp.float32) * phys.control_interval
    ahead = jnp.arange(track.shape[0], dtype=jnp.float32) * dt

    def gain(T, z):
        _, phi_rv = cw.transition(sim.ref.mean_motion, T)
        return -jnp.linalg.solve(phi_rv, orbit.lvlh(sim.ref, t + T) @ z)

    dv = jax.vmap(gain)(jnp.maximum(ahead, min_time_to_go), track)
    cost = jnp.sum(dv * dv, -1)
    cost = jnp.where(jnp.isfinite(cost) & (ahead >= min_time_to_go), cost, jnp.inf)
    best = jnp.argmin(cost)
    return jnp.where(jnp.isfinite(cost[best]), dv[best], 0.0)


def action(env, sim: physics.SimState, cfg: ReferenceConfig = ReferenceConfig()):
    """Physics demand [3] in [-1, 1] of the law ``cfg.guidance`` for ``env``
    (a PursuitEnv) in state ``sim`` (``env.action_for`` turns it into the
    env's action)."""
    if cfg.guidance == "coast":
        miss, _, _, track = env.closest_point(sim)
        gain = coast_gain(miss, velocity_to_gain_on_track(sim, env.phys, track, env.track_interval,
                                                          cfg.min_time_to_go), cfg)
    else:
        gain = velocity_to_gain(sim, env.phys, cfg)
    return demand_for(env, sim, gain, cfg)


def coast_gain(miss, gain, cfg: ReferenceConfig = ReferenceConfig()):
    """The coast law's velocity change [3]: the intercept's ``gain`` [3] m/s
    while the predicted closest approach ``miss`` [] m is outside
    ``cfg.miss_tolerance``, else none."""
    return jnp.where(miss > cfg.miss_tolerance, gain, 0.0)


def demand_for(env, sim: physics.SimState, gain, cfg: ReferenceConfig = ReferenceConfig()):
    """Physics demand [3] in [-1, 1] that makes the velocity change ``gain``
    [3] m/s (local frame) in one burn as far as ``env``'s body can push,
    or none where it is under ``cfg.deadband``."""
    phys, body = env.phys, env.body
    t = sim.steps.astype(jnp.float32) * phys.control_interval
    frame = orbit.lvlh(sim.ref, t)
    dv = frame.T @ gain                                                   # ECI
    dv = jnp.where(jnp.linalg.norm(dv) < cfg.deadband, 0.0, dv)

    # The demand is per axis of the guidance frame, as a fraction of the force
    # the body has along it (see physics.throttles).
    guide = physics.guidance_frame(sim.ref, t, phys)
    force = body.mass * dv / phys.burn_time
    if phys.dynamics == "paper":
        bound = jnp.maximum(body.axis_force[0::2], body.axis_force[1::2])
        f = guide @ force
        return jnp.clip(jnp.where(bound > 0, f / jnp.maximum(bound, 1e-9), 0.0), -1.0, 1.0)
    rot = attitude.quat_to_mat(sim.q)
    f_body = rot.T @ force
    avail = jnp.where(f_body >= 0, body.axis_force[0::2], body.axis_force[1::2])
    d_body = jnp.clip(jnp.where(avail > 0, f_body / jnp.maximum(avail, 1e-9), 0.0), -1.0, 1.0)
    return jnp.clip(guide @ rot @ d_body, -1.0, 1.0)


def evaluate(env, episodes: int, seed: int = 0, cfg: ReferenceConfig = ReferenceConfig()) -> dict:
    """Run the law for ``episodes`` fresh episodes of ``env``: the report of
    :func:`policy_io.summarize`, plus the tank size in kg."""
    import jax

    from spacemod_mjx import policy_io

    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    control = lambda s: env.action_for(action(env, s.pipeline_state, cfg))
    r = policy_io.summarize(*jax.jit(jax.vmap(lambda k: policy_io.episode_outcome(env, control, k)))(keys))
    return {**r, "tank_kg": float(env.body.impulse_budget) / (env.phys.specific_impulse * 9.80665)}
