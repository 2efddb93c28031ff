"""Where one population-PPO update spends its time: the rollout against the learning.

    python scripts/profile_update.py --population 16 --out results/profile_update.json
    python scripts/profile_update.py --population 192 --env both --parts chunk   # a sweep group's program
    python scripts/profile_update.py --parts chunk --set substep_unroll=5
    python scripts/profile_update.py --envs 256 --unroll-length 8 --parts chunk   # the same batch, twice the chain
    python scripts/profile_update.py --minibatches 2 --parts chunk   # half the SGD steps

An update is a rollout (``unroll_length`` control steps of every env, with
the policy's inference) followed by learning from it (the observation
statistics, then ``num_epochs`` x ``num_minibatches`` SGD steps, each with
GAE inside the loss). This compiles each of the two alone, batched over the
population exactly as the trainer batches them, and the whole update, and
times them on the same members and data after a warm-up. It also times an
update inside the trainer's chunk program (``updates_per_chunk`` updates in
one call), which is what a generation runs.
"""

import argparse
import dataclasses
import json
import time

import jax
import numpy as np

from spacemod_mjx import benchmarks, ppo
from spacemod_mjx.config import MorphologyConfig, PPOConfig, TaskConfig
from spacemod_mjx.io import atomic_write_text


def timed(fn, args, repeats: int) -> tuple[float, float, object]:
    """(seconds of the first call, which compiles; median seconds of the next
    ``repeats``; the output)."""
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        walls.append(time.perf_counter() - t0)
    return first, float(np.median(walls)), out


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--population", type=int, default=16)
    p.add_argument("--envs", type=int, default=PPOConfig.num_envs, help="envs per member (PPOConfig.num_envs)")
    p.add_argument("--unroll-length", type=int, default=PPOConfig.unroll_length,
                   help="control steps per env in an update's rollout (PPOConfig.unroll_length)")
    p.add_argument("--minibatches", type=int, default=PPOConfig.num_minibatches,
                   help="SGD minibatches per epoch (PPOConfig.num_minibatches)")
    p.add_argument("--env", default="meenv", choices=["feenv", "meenv", "both"],
                   help="both: FEEnv and MEEnv members alternating in one program, as in a sweep group")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--parts", nargs="+", default=["rollout", "learn", "update", "chunk"],
                   choices=["rollout", "learn", "update", "chunk"],
                   help="what to time (each compiles a program of its own; learn needs rollout's data)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="change a field of PhysicsConfig (repeatable), as in bench_physics.py")
    p.add_argument("--out", default=None)
    a = p.parse_args()
    cfg = PPOConfig(num_envs=a.envs, unroll_length=a.unroll_length, num_minibatches=a.minibatches)
    task, phys, morph = TaskConfig(), benchmarks.physics_config(a.set), MorphologyConfig()
    genomes = benchmarks.random_genome_list(jax.random.PRNGKey(a.seed), a.population)
    envs = [("feenv", "meenv")[i % 2] for i in range(a.population)] if a.env == "both" else a.env
    env, models, in_axes, bodies = ppo.population_setup(genomes, envs, task, phys, morph)
    pop = ppo.cached_population(env, in_axes, cfg, cfg.updates_per_chunk)
    members = pop.init(ppo.member_keys(a.seed, a.population), models, bodies)

    fns = ppo.member_fns(env, cfg)
    # The keys an update gives its two halves.
    _, k_roll, k_sgd = (jax.vmap(lambda k: jax.random.split(k, 3))(members.key)).swapaxes(0, 1)
    rollout = jax.jit(jax.vmap(fns.rollout, in_axes=(0, 0, in_axes, 0)))
    learn = jax.jit(jax.vmap(fns.learn))
    update = jax.jit(jax.vmap(fns.update, in_axes=(0, in_axes, 0)))
    data = None

    rows = {}
    for name, fn, args in (("rollout", rollout, (k_roll, members, models, bodies)), ("learn", learn, None),
                           ("update", update, (members, models, bodies)),
                           ("chunk", pop.chunk, (members, models, bodies))):
        if name not in a.parts and not (name == "rollout" and "learn" in a.parts):
            continue
        first, wall, out = timed(fn, args or (k_sgd, members, data), a.repeats)
        if name == "rollout":
            data = out[1]
        per_update = wall / (pop.updates if name == "chunk" else 1)
        rows[name] = {"first_call_s": first, "ms": wall * 1e3, "ms_per_update": per_update * 1e3}
        print(f"{name:8s} first call {first:6.1f} s   {wall * 1e3:8.2f} ms   {per_update * 1e3:7.2f} ms per update")
    steps = a.population * cfg.steps_per_update
    summary = {
        "device": str(jax.devices()[0].device_kind), "backend": jax.default_backend(),
        "population": a.population, "envs": a.envs, "env": a.env, "unroll_length": cfg.unroll_length,
        "sgd_steps_per_update": cfg.num_epochs * cfg.num_minibatches, "rows": rows,
        "parts": a.parts,
        "ppo": dataclasses.asdict(cfg), "physics": dataclasses.asdict(phys),
        "command": f"python scripts/profile_update.py --population {a.population} --envs {a.envs} "
                   f"--unroll-length {a.unroll_length} --minibatches {a.minibatches} --env {a.env} --repeats {a.repeats} --parts {' '.join(a.parts)}"
                   + "".join(f" --set {item}" for item in a.set),
    }
    whole = rows.get("chunk", rows.get("update"))
    if whole:
        summary["env_steps_per_s_with_learning"] = steps / (whole["ms_per_update"] / 1e3)
        line = f"{summary['env_steps_per_s_with_learning']:,.0f} env steps/s with learning"
        if "rollout" in rows:
            summary["rollout_share_of_update"] = rows["rollout"]["ms"] / whole["ms_per_update"]
            line = f"rollout {summary['rollout_share_of_update']:.0%} of an update; " + line
        print(line)
    if a.out:
        atomic_write_text(a.out, json.dumps(summary, indent=1) + "\n")
