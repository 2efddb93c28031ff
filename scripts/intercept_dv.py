"""The cheapest single-burn intercept from the task's starts, by the CW equations.

    python scripts/intercept_dv.py --starts 4000 --distance 50000

For random start directions at ``--distance`` with the drift-free velocity
(the task's start), finds the one impulse that puts the pursuer on the
evader after a flight time T, minimised over T from 300 s to the episode's
end. Prints the quantiles of that delta-v: the lower bound on what an
efficient policy spends on the intercept itself.
"""

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import cw
from spacemod_mjx.config import PhysicsConfig, TaskConfig

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--starts", type=int, default=4000)
    p.add_argument("--distance", type=float, default=TaskConfig.start_distance)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    jax.config.update("jax_enable_x64", True)
    phys, task = PhysicsConfig(), TaskConfig()
    n = float(np.sqrt(3.986004418e14 / phys.orbit_radius ** 3))
    u = np.random.default_rng(a.seed).normal(size=(a.starts, 3))
    x0 = a.distance * u / np.linalg.norm(u, axis=1, keepdims=True)
    v0 = np.stack([np.zeros(a.starts), -2 * n * x0[:, 0], np.zeros(a.starts)], 1)   # drift-free, LVLH
    flight = np.arange(300.0, task.episode_steps * phys.control_interval, 50.0)

    def cost(t):
        v = jax.vmap(lambda x: cw.required_velocity(x, n, t))(jnp.asarray(x0))
        return jnp.linalg.norm(v - v0, axis=1)

    dv = np.asarray(jax.jit(jax.vmap(cost))(jnp.asarray(flight)))            # [T, starts]
    dv = np.where(np.isfinite(dv), dv, np.inf).min(axis=0)
    q = dict(zip(["min", "p10", "p50", "p90", "max"], np.percentile(dv, [0, 10, 50, 90, 100]).round(2).tolist()))
    print(json.dumps({"starts": a.starts, "distance_m": a.distance, "single_burn_dv_m_per_s": q}))
