"""Where one control step of the trainer's rollout spends its time, outside the physics.

    python scripts/profile_step.py --population 4 --envs 64 --out results/profile_step_cpu.json

Times ``--steps`` control steps (one unroll) of P random bodies x N envs,
batched as the trainer batches them, three ways, each a program of its own:

    physics   physics.control_step alone (the burn and the coast)
    env       PursuitEnv.step: the physics, then the reward and the
              observation (the zero-effort miss is a 60-step orbit prediction)
    trainer   the auto-reset env the trainer collects from: env, plus the
              restart of finished episodes (and, once per unroll, the draw of
              the next starts)

The differences are what the task and the restarts cost. The policy's
inference is not included (scripts/profile_update.py times the rollout with
it). The repeats are interleaved so that a busy machine slows all three alike.
"""

import argparse
import json
import time

import jax
import numpy as np

from spacemod_mjx import benchmarks, physics, ppo
from spacemod_mjx.config import MorphologyConfig, PhysicsConfig, TaskConfig
from spacemod_mjx.envs import pursuit
from spacemod_mjx.io import atomic_write_text


def programs(env: pursuit.PursuitEnv, in_axes, steps: int) -> dict:
    """name -> jitted (models, bodies, states [P, N], actions [P, N, 3]) -> states."""
    def per_env(fn):
        return jax.vmap(jax.vmap(fn, in_axes=(None, None, 0, 0)), in_axes=(in_axes, 0, 0, 0))

    def physics_only(model, body, s, a):
        e = env.with_morphology(model, body)
        sim, _ = physics.control_step(e.body, e.phys, e.fleeing, s.pipeline_state, e.demand(a))
        return s.replace(pipeline_state=sim)

    def env_step(model, body, s, a):
        return env.with_morphology(model, body).step(s, a)

    def trainer_step(model, body, s, a):
        return ppo.AutoReset(env.with_morphology(model, body)).step(s, a)

    def refresh(model, body, s, a):
        return ppo.AutoReset(env.with_morphology(model, body)).refresh(s)

    def unroll(step, first=None):
        step, first = per_env(step), first and per_env(first)

        def run(models, bodies, states, actions):
            if first is not None:
                states = first(models, bodies, states, actions)
            return jax.lax.scan(lambda s, _: (step(models, bodies, s, actions), None), states, None,
                                length=steps)[0]
        return jax.jit(run)

    return {"physics": unroll(physics_only), "env": unroll(env_step), "trainer": unroll(trainer_step, refresh)}


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--population", type=int, default=4)
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--env", default="meenv", choices=["feenv", "meenv"])
    p.add_argument("--steps", type=int, default=8, help="control steps per call (PPOConfig.unroll_length)")
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None)
    a = p.parse_args()
    task, phys, morph = TaskConfig(), PhysicsConfig(), MorphologyConfig()
    genomes = benchmarks.random_genome_list(jax.random.PRNGKey(a.seed), a.population)
    env, models, in_axes, bodies = ppo.population_setup(genomes, a.env, task, phys, morph)
    train_env = env.for_training()
    reset = jax.jit(jax.vmap(jax.vmap(lambda m, b, k: ppo.AutoReset(train_env.with_morphology(m, b)).reset(k),
                                      in_axes=(None, None, 0)), in_axes=(in_axes, 0, 0)))
    keys = jax.random.split(jax.random.PRNGKey(a.seed + 1), a.population * a.envs).reshape(
        a.population, a.envs, -1)
    states = reset(models, bodies, keys)
    actions = jax.random.uniform(jax.random.PRNGKey(a.seed + 2), (a.population, a.envs, 3), minval=-1, maxval=1)
    fns = programs(train_env, in_axes, a.steps)
    compile_s = {}
    for name, fn in fns.items():
        t0 = time.perf_counter()
        jax.block_until_ready(fn(models, bodies, states, actions))
        compile_s[name] = time.perf_counter() - t0
    walls = {name: [] for name in fns}
    for _ in range(a.repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            jax.block_until_ready(fn(models, bodies, states, actions))
            walls[name].append(time.perf_counter() - t0)
    ms = {name: 1e3 * float(np.median(w)) / a.steps for name, w in walls.items()}
    result = {"device": jax.devices()[0].device_kind, "backend": jax.default_backend(), "population": a.population,
              "envs": a.envs, "env": a.env, "steps": a.steps, "repeats": a.repeats,
              "ms_per_control_step": ms,
              "min_ms_per_control_step": {n: 1e3 * min(w) / a.steps for n, w in walls.items()},
              "first_call_s": compile_s,
              "task_ms": ms["env"] - ms["physics"], "restart_ms": ms["trainer"] - ms["env"]}
    print(json.dumps(result))
    if a.out:
        atomic_write_text(a.out, json.dumps(result, indent=1) + "\n")
