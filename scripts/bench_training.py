"""Population PPO against brax's ppo.train run one body after another, same device, same run.

    python scripts/bench_training.py --population 16 --steps 204800 --brax-runs 2 --out results/bench_training.json

Trains P random bodies at once with spacemod's trainer, then trains
``--brax-runs`` of the same bodies with brax's ppo.train, one after another,
with the same hyper-parameters and steps per body. The brax time for all P is
the measured mean per body times P. Wall times include compilation, since a
user running brax body by body pays it for each body. brax runs without its
evaluation rollouts (``run_evals=False``, as ``spacemod bench`` runs it): our
trainer has no such pass, and brax's default two of them (128 envs x a whole
episode each, and their compilation) would be charged to brax alone.
``--brax-evals 2`` puts them back, as this script ran brax before.
"""

import argparse
import dataclasses
import json
import time

import jax

from spacemod_mjx import baseline, benchmarks, ppo
from spacemod_mjx.config import MorphologyConfig, PPOConfig, PhysicsConfig, TaskConfig, from_flag, json_object
from spacemod_mjx.envs import pursuit
from spacemod_mjx.io import atomic_write_text

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--population", type=int, default=16)
    p.add_argument("--steps", type=int, default=204_800)
    p.add_argument("--brax-runs", type=int, default=2)
    p.add_argument("--env", default="meenv", choices=list(pursuit.ENVS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--brax-evals", type=int, default=0,
                   help="brax's own evaluation points (its num_evals with run_evals); 0: none")
    p.add_argument("--ppo", type=json_object, default=None,
                   help='PPOConfig overrides as JSON, e.g. \'{"num_envs": 256, "unroll_length": 8}\'')
    p.add_argument("--out", default=None)
    a = p.parse_args()
    cfg = from_flag(p, PPOConfig, {**(a.ppo or {}), "total_steps": a.steps})
    if a.brax_evals < 0:
        p.error(f"--brax-evals must be at least 0, got {a.brax_evals}")
    task, phys, morph = TaskConfig(), PhysicsConfig(), MorphologyConfig()
    gs = benchmarks.random_genome_list(jax.random.PRNGKey(a.seed), a.population)

    t0 = time.perf_counter()
    res = ppo.train(a.seed, gs, a.env, cfg, task, phys, morph, log=print)
    ours = time.perf_counter() - t0
    steps = cfg.num_updates * cfg.steps_per_update
    print(f"population PPO: {a.population} bodies x {steps} steps in {ours:.1f} s")

    brax_walls = []
    for i in range(a.brax_runs):
        env = pursuit.for_genome(a.env, gs[i], task, phys, morph)
        _, wall, _ = baseline.train(env, cfg, a.seed, num_evals=max(a.brax_evals, 1),
                                    run_evals=a.brax_evals > 0)
        brax_walls.append(wall)
        print(f"brax ppo.train body {i}: {wall:.1f} s")
    per_body = sum(brax_walls) / len(brax_walls) if brax_walls else None
    row = {
        "device": str(jax.devices()[0].device_kind), "backend": jax.default_backend(),
        "population": a.population, "env": a.env, "steps_per_body": steps,
        "ours_seconds": ours, "train_steps_per_s": a.population * steps / ours,
        "baseline_brax_seconds_per_morphology": per_body, "brax_runs": brax_walls,
        "brax_sequential_seconds_for_population": per_body and per_body * a.population,
        "speedup": per_body and per_body * a.population / ours, "ppo": dataclasses.asdict(cfg),
        "command": "python scripts/bench_training.py " + " ".join(
            f"--{k.replace('_', '-')} " + (f"'{json.dumps(v)}'" if k == "ppo" else str(v))
            for k, v in vars(a).items() if v is not None and k != "out"),
    }
    print(json.dumps(row))
    if a.out:
        atomic_write_text(a.out, json.dumps(row, indent=1))
