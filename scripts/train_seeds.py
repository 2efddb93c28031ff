"""Train one body under several seeds at once and evaluate every seed.

    python scripts/train_seeds.py assets/genomes/six_thrusters.json --env feenv --seeds 8 \
        --steps 800000 --episodes 256 --out results/seeds_six_feenv.json

The population trainer runs the seeds as members of one population (member i
gets the key of seed i), so a sweep over seeds costs one training run on an
accelerator. Each member's deterministic policy then runs ``--episodes`` fresh
episodes, all members in one vectorised program. Writes the per-seed
evaluation, the learning curves (per update, every seed) and their summary.
"""

import argparse
import dataclasses
import json
import time
from pathlib import Path

import jax
import numpy as np

from spacemod_mjx import genome_json, policy_io, ppo
from spacemod_mjx.config import GenomeConfig, MorphologyConfig, PPOConfig, PhysicsConfig, TaskConfig, from_flag, json_object
from spacemod_mjx.envs import pursuit
from spacemod_mjx.io import atomic_write_text


def evaluate_members(env, cfg: PPOConfig, members: ppo.Member, episodes: int, seed: int) -> list[dict]:
    """The eval report of every member's deterministic policy on ``env`` (one shared body)."""
    nets = ppo.make_networks(cfg, env.observation_size, env.action_size)
    outcomes = policy_io.params_outcomes(env, nets, episodes, seed)
    outs = jax.jit(jax.vmap(outcomes))(members.normalizer, members.params.policy)
    outs = [np.asarray(x) for x in outs]
    return [policy_io.summarize(*(x[i] for x in outs)) for i in range(outs[0].shape[0])]


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("genome", type=Path)
    p.add_argument("--env", default="feenv", choices=list(pursuit.ENVS))
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--seed", type=int, default=0, help="key of the population; member i is seed i of it")
    p.add_argument("--steps", type=int, default=PPOConfig.total_steps)
    p.add_argument("--episodes", type=int, default=256)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--ppo", type=json_object, default={}, help='PPOConfig overrides as JSON, e.g. \'{"num_envs": 32}\'')
    p.add_argument("--task", type=json_object, default={}, help="TaskConfig overrides as JSON")
    p.add_argument("--physics", type=json_object, default={}, help="PhysicsConfig overrides as JSON")
    a = p.parse_args()
    cfg = from_flag(p, PPOConfig, {**a.ppo, "total_steps": a.steps})
    task, phys = from_flag(p, TaskConfig, a.task), from_flag(p, PhysicsConfig, a.physics)
    morph = MorphologyConfig()
    g = genome_json.load(a.genome, GenomeConfig())
    res = ppo.train(a.seed, [g] * a.seeds, a.env, cfg, task, phys, morph)
    t0 = time.perf_counter()
    env = pursuit.for_genome(a.env, g, task, phys, morph)
    rows = evaluate_members(env, cfg, res.members, a.episodes, a.seed + 1000)
    eval_wall = time.perf_counter() - t0
    success = np.array([r["success_rate"] for r in rows])
    for i, r in enumerate(rows):
        print(f"seed {i}: " + json.dumps(r))
    print(f"success over {a.seeds} seeds: mean {success.mean():.3f}  min {success.min():.3f}  "
          f"max {success.max():.3f}  ({res.wall:.0f} s training, {eval_wall:.0f} s eval)")
    overrides = "".join(f" --{k} '{json.dumps(v)}'" for k, v in
                        (("ppo", a.ppo), ("task", a.task), ("physics", a.physics)) if v)
    atomic_write_text(a.out, json.dumps({
        "command": f"python scripts/train_seeds.py {a.genome} --env {a.env} --seeds {a.seeds} --seed {a.seed} "
                   f"--steps {a.steps} --episodes {a.episodes}{overrides}",
        "device": str(jax.devices()[0].device_kind), "train_wall_s": res.wall, "eval_wall_s": eval_wall,
        "success_mean": float(success.mean()), "success_min": float(success.min()),
        "success_max": float(success.max()), "eval": rows,
        "curves": {k: np.asarray(v).tolist() for k, v in res.curves.items() if k in
                   ("mean_return", "success_rate", "fuel_used")},
        "steps_per_update": cfg.steps_per_update,
        "ppo": dataclasses.asdict(cfg), "task": dataclasses.asdict(task), "physics": dataclasses.asdict(phys),
    }, indent=1))
