"""A hand-made pursuit law: Clohessy-Wiltshire targeting, re-planned every step.

At every control step the law asks which relative velocity would carry the
pursuer onto the evader after the time to go, under the linearised relative
dynamics about the reference orbit (the CW equations), and burns toward it.
It rides the free relative-orbit motion instead of fighting the differential
gravity, which a straight line-of-sight law would pay for at ~0.06 m/s^2 at
50 km, more delta-v than any tank holds. It is the proof that the task can be
solved with the paper's fuel and time, and the fuel baseline a learned policy
must beat.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from spacemod_mjx import attitude, orbit, physics


@dataclasses.dataclass(frozen=True)
class ReferenceConfig:
    arrival: float = 4_200.0
    """s after the start at which the first plan arrives (about half an orbit,
    where a CW transfer is cheapest for this geometry)."""
    min_time_to_go: float = 600.0
    """s; the plan never aims closer in time than this, so late re-plans stay gentle."""
    deadband: float = 0.2
    """m/s; smaller velocity corrections are skipped to save fuel."""


def cw_required_velocity(x, n, time_to_go):
    """Relative velocity (rotating frame) that reaches the origin after time_to_go.

    x: [3] relative position in the radial / along-track / normal frame, m.
    n: [] mean motion, rad/s. Returns [3] m/s.
    """
    nt = n * time_to_go
    c, s = jnp.cos(nt), jnp.sin(nt)
    phi_rr = jnp.array([[4 - 3 * c, 0.0, 0.0], [6 * (s - nt), 1.0, 0.0], [0.0, 0.0, c]])
    phi_rv = jnp.array([[s / n, 2 * (1 - c) / n, 0.0],
                        [2 * (c - 1) / n, (4 * s - 3 * nt) / n, 0.0],
                        [0.0, 0.0, s / n]])
    return jnp.linalg.solve(phi_rv, -phi_rr @ x)


def action(env, sim: physics.SimState, cfg: ReferenceConfig = ReferenceConfig()):
    """Demand [3] in [-1, 1] for ``env`` (a PursuitEnv) in state ``sim``."""
    phys, body = env.phys, env.body
    t = sim.steps.astype(jnp.float32) * phys.control_interval
    ref = sim.ref
    n = ref.mean_motion
    r_hat = orbit.direction(ref, t)
    h_hat = jnp.cross(ref.e1, ref.e2)
    frame = jnp.stack([r_hat, jnp.cross(h_hat, r_hat), h_hat])
    r = physics.relative_position(sim)
    v = physics.relative_velocity(sim)
    x = frame @ r
    x_dot = frame @ (v - jnp.cross(n * h_hat, r))
    time_to_go = jnp.maximum(cfg.arrival - t, cfg.min_time_to_go)
    dv = frame.T @ (cw_required_velocity(x, n, time_to_go) - x_dot)
    dv = jnp.where(jnp.linalg.norm(dv) < cfg.deadband, 0.0, dv)

    force = body.mass * dv / phys.burn_time
    if phys.dynamics == "paper":
        bound = jnp.maximum(body.axis_force[0::2], body.axis_force[1::2])
        return jnp.clip(jnp.where(bound > 0, force / jnp.maximum(bound, 1e-9), 0.0), -1.0, 1.0)
    rot = attitude.quat_to_mat(sim.q)
    f_body = rot.T @ force
    avail = jnp.where(f_body >= 0, body.axis_force[0::2], body.axis_force[1::2])
    d_body = jnp.clip(jnp.where(avail > 0, f_body / jnp.maximum(avail, 1e-9), 0.0), -1.0, 1.0)
    return jnp.clip(rot @ d_body, -1.0, 1.0)


def evaluate(env, episodes: int, seed: int = 0, cfg: ReferenceConfig = ReferenceConfig()) -> dict:
    """Run the law for ``episodes`` fresh episodes of ``env``: success rate, fuel, time."""
    import jax
    import numpy as np

    steps = env.task.episode_steps

    def episode(key):
        s = env.reset(key)

        def one(c, _):
            s, done, succ, fuel, t = c
            s2 = env.step(s, action(env, s.pipeline_state, cfg))
            alive = 1.0 - done
            succ = jnp.maximum(succ, alive * s2.metrics["success"])
            fuel = jnp.where(alive > 0, s2.metrics["fuel_used"], fuel)
            t = jnp.where(alive > 0, s2.metrics["time"], t)
            return (s2, jnp.maximum(done, s2.done), succ, fuel, t), None

        zero = jnp.zeros((), jnp.float32)
        (_, _, succ, fuel, t), _ = jax.lax.scan(one, (s, zero, zero, zero, zero), None, length=steps)
        return succ, fuel, t

    succ, fuel, t = (np.asarray(x) for x in jax.jit(jax.vmap(episode))(
        jax.random.split(jax.random.PRNGKey(seed), episodes)))
    won = succ > 0
    return {
        "episodes": episodes,
        "success_rate": float(won.mean()),
        "fuel_used_kg_mean": float(fuel.mean()),
        "fuel_used_kg_success_mean": float(fuel[won].mean()) if won.any() else None,
        "time_to_success_s_median": float(np.median(t[won])) if won.any() else None,
        "tank_kg": float(env.body.impulse_budget) / (env.phys.specific_impulse * 9.80665),
    }
