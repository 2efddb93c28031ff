"""Measured throughput of the physics: random-action rollouts of P bodies x N envs."""

from __future__ import annotations

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import mjcf, operators, physics, rollout, scenario
from spacemod_mjx._mjx import mjx
from spacemod_mjx.config import GenomeConfig, MorphologyConfig, PhysicsConfig


def random_bodies(key, population: int, cfg: GenomeConfig = GenomeConfig(), lo: int = 4):
    """P random valid genomes with 4..max_modules modules (stacked pytree)."""
    k_n, k_g = jax.random.split(key)
    sizes = jax.random.randint(k_n, (population,), lo, cfg.max_modules + 1)
    pop, ok = jax.jit(jax.vmap(lambda k, n: operators.random_genome(k, n, cfg)))(
        jax.random.split(k_g, population), sizes)
    operators.check_bred(ok, "random genomes")
    return pop


def build(population: int, seed: int = 0, phys: PhysicsConfig = PhysicsConfig(),
          morph: MorphologyConfig = MorphologyConfig()):
    """(genomes, batched mjx.Model, in_axes, Body[P], one mjx.Data)."""
    genomes = random_bodies(jax.random.PRNGKey(seed), population)
    model, in_axes = mjcf.batch_models(genomes, morph, phys)
    bodies = jax.vmap(lambda g: physics.body_from_genome(g, morph, phys))(genomes)
    data = mjx.make_data(mjcf.model_slice(model, in_axes, 0))
    return genomes, model, in_axes, bodies, data


def rollout_fn(in_axes, data, phys: PhysicsConfig, fleeing: bool, steps: int):
    """jit: (keys [P, N], model, bodies) -> (final rho [P, N, 3], all finite [P, N]).

    Nothing is recorded per step, so long stress runs (10^4 steps) fit in memory;
    finiteness is checked on the whole state after every control interval.
    """
    def one_env(key, model, body):
        k0, k1 = jax.random.split(key)
        state = scenario.initial_state(k0, data, phys)

        def one(carry, k):
            state, finite = carry
            state, _ = physics.control_step(model, body, phys, fleeing, state,
                                            rollout.random_policy(k, state))
            ok = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(state)]))
            return (state, finite & ok), None

        (final, finite), _ = jax.lax.scan(one, (state, jnp.bool_(True)), jax.random.split(k1, steps))
        return final.pursuer.rho, finite

    per_body = jax.vmap(one_env, in_axes=(0, None, None))
    return jax.jit(jax.vmap(per_body, in_axes=(0, in_axes, 0)))


def env_throughput(population: int, envs: int, steps: int, seed: int = 0, repeats: int = 2,
                   phys: PhysicsConfig = PhysicsConfig(), fleeing: bool = True) -> dict:
    """Random-action env steps per second at P x N, after compilation."""
    _, model, in_axes, bodies, data = build(population, seed, phys)
    fn = rollout_fn(in_axes, data, phys, fleeing, steps)
    keys = jax.random.split(jax.random.PRNGKey(seed + 1), population * envs).reshape(population, envs, -1)
    t0 = time.perf_counter()
    rho, finite = fn(keys, model, bodies)
    jax.block_until_ready(rho)
    compile_s = time.perf_counter() - t0
    times = []
    for r in range(repeats):
        keys = jax.random.split(jax.random.PRNGKey(seed + 2 + r), population * envs).reshape(population, envs, -1)
        t0 = time.perf_counter()
        rho, finite = fn(keys, model, bodies)
        jax.block_until_ready(rho)
        times.append(time.perf_counter() - t0)
    # repeats=0 (long stress runs) times the first call, compilation included.
    best = min(times) if times else compile_s
    return {
        "population": population, "envs": envs, "control_steps": steps,
        "env_steps_per_s": population * envs * steps / best,
        "physics_substeps_per_control_step": phys.burn_substeps + phys.coast_substeps,
        "seconds": best, "first_call_seconds": compile_s,
        "all_finite": bool(np.asarray(finite).all()),
        "device": str(jax.devices()[0].device_kind), "backend": jax.default_backend(),
        "physics": dataclasses.asdict(phys),
    }
