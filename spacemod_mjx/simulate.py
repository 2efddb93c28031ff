"""``spacemod simulate``: one body, N control intervals, a float64 ECI trajectory."""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np
from spacemod_mjx._mjx import mjx

from spacemod_mjx import genome as G
from spacemod_mjx import mjcf, physics, rollout, scenario
from spacemod_mjx.config import MorphologyConfig, PhysicsConfig
from spacemod_mjx.io import atomic_write


def trajectory(g: G.Genome, env: str, policy: str, steps: int, seed: int,
               morph: MorphologyConfig = MorphologyConfig(), phys: PhysicsConfig = PhysicsConfig()) -> dict:
    """Run the rollout and return the arrays ``simulate`` writes (float64, ECI)."""
    model = mjcf.put_model(mjcf.padded_model(g, g.max_modules, morph, phys))
    body = physics.body_from_genome(jax.tree_util.tree_map(jnp.asarray, g), morph, phys)
    fleeing = env == "meenv"
    k_init, k_run = jax.random.split(jax.random.PRNGKey(seed))

    @jax.jit
    def run(k_init, k_run):
        state = scenario.initial_state(k_init, mjx.make_data(model), phys)
        _, rec = rollout.rollout(k_run, model, body, phys, fleeing, state, rollout.POLICIES[policy], steps)
        return state.ref, rec

    ref, rec = run(k_init, k_run)
    return rollout.to_eci_arrays(ref, rec, phys)


def simulate(g: G.Genome, env: str, policy: str, steps: int, seed: int, out,
             morph: MorphologyConfig = MorphologyConfig(), phys: PhysicsConfig = PhysicsConfig()) -> str:
    """Write ``out`` (.npz) atomically and return a one-paragraph report."""
    start = time.perf_counter()
    arrays = trajectory(g, env, policy, steps, seed, morph, phys)
    wall = time.perf_counter() - start
    if not all(np.isfinite(v).all() for v in arrays.values()):
        raise FloatingPointError("simulation produced NaN or inf")
    atomic_write(out, lambda tmp: np.savez(open(tmp, "wb"), **arrays))
    d = np.linalg.norm(arrays["r_p"] - arrays["r_e"], axis=-1)
    return (f"wrote {out}: {steps} control steps ({steps * phys.control_interval:g} s) in {wall:.1f} s; "
            f"distance {d[0]:.0f} m -> {d[-1]:.0f} m (min {d.min():.0f} m); "
            f"fuel used {arrays['fuel_used'][-1]:.3f} kg; max body rate {np.abs(arrays['w_p']).max():.3g} rad/s")
