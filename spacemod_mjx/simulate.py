"""``spacemod simulate``: one body, N control intervals, a float64 ECI trajectory."""

from __future__ import annotations

import time

import jax
import numpy as np

from spacemod_mjx import genome as G
from spacemod_mjx import rollout
from spacemod_mjx.config import MorphologyConfig, PhysicsConfig, TaskConfig
from spacemod_mjx.envs import pursuit
from spacemod_mjx.io import atomic_write


def trajectory(g: G.Genome, env: str, policy, steps: int, seed: int,
               morph: MorphologyConfig = MorphologyConfig(), phys: PhysicsConfig = PhysicsConfig(),
               task: TaskConfig = TaskConfig()) -> dict:
    """Run the env for ``steps`` steps, ignoring episode ends; return the arrays
    ``simulate`` writes (float64, ECI). ``policy`` is "zero", "random" or a
    trained ``act(obs) -> action``."""
    e = pursuit.for_genome(env, g, task, phys, morph)
    if callable(policy):          # a trained policy: act(obs) -> action
        act = policy
        chosen = lambda key, sim: act(e.observe(sim))
    else:
        chosen = rollout.POLICIES[policy]

    @jax.jit
    def run(key):
        first, rec, _ = rollout.env_rollout(key, e, chosen, steps)
        return first.pipeline_state.ref, rec

    ref, rec = run(jax.random.PRNGKey(seed))
    return rollout.to_eci_arrays(ref, rec, phys)


def simulate(g: G.Genome, env: str, policy, steps: int, seed: int, out,
             morph: MorphologyConfig = MorphologyConfig(), phys: PhysicsConfig = PhysicsConfig(),
             task: TaskConfig = TaskConfig()) -> str:
    """Write ``out`` (.npz) atomically and return a one-paragraph report."""
    start = time.perf_counter()
    arrays = trajectory(g, env, policy, steps, seed, morph, phys, task)
    wall = time.perf_counter() - start
    if not all(np.isfinite(v).all() for v in arrays.values()):
        raise FloatingPointError("simulation produced NaN or inf")
    atomic_write(out, lambda tmp: np.savez(open(tmp, "wb"), **arrays))
    d = np.linalg.norm(arrays["r_p"] - arrays["r_e"], axis=-1)
    return (f"wrote {out}: {steps} control steps ({steps * phys.control_interval:g} s) in {wall:.1f} s; "
            f"distance {d[0]:.0f} m -> {d[-1]:.0f} m (min {d.min():.0f} m); "
            f"fuel used {arrays['fuel_used'][-1]:.3f} kg; max body rate {np.abs(arrays['w_p']).max():.3g} rad/s")
