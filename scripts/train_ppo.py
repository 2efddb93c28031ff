"""Train PPO on one or more bodies, then evaluate each deterministic policy.

    python scripts/train_ppo.py assets/genomes/six_thrusters.json --env feenv --steps 800000 \
        --seed 0 --episodes 256 --out results/ppo_six_feenv

Writes the checkpoints (DIR/member_<i>/) and DIR/eval.json (wall time, F and
the evaluation of every member); prints progress per chunk of updates.
"""

import argparse
import dataclasses
import faulthandler
import json
import time
from pathlib import Path

import jax

from spacemod_mjx import genome_json, policy_io, ppo
from spacemod_mjx.config import GenomeConfig, MorphologyConfig, PPOConfig, PhysicsConfig, TaskConfig, from_flag, json_object
from spacemod_mjx.envs import pursuit
from spacemod_mjx.io import atomic_write_text

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("genomes", nargs="+", type=Path)
    p.add_argument("--env", default="feenv", choices=list(pursuit.ENVS))
    p.add_argument("--steps", type=int, default=PPOConfig.total_steps)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episodes", type=int, default=256)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--ppo", type=json_object, default={}, help='PPOConfig overrides as JSON, e.g. \'{"num_envs": 128}\'')
    p.add_argument("--task", type=json_object, default={}, help="TaskConfig overrides as JSON")
    p.add_argument("--physics", type=json_object, default={}, help="PhysicsConfig overrides as JSON")
    p.add_argument("--hang-dump", type=float, default=0, help="dump stacks and exit after this many s (0: off)")
    a = p.parse_args()
    if a.hang_dump:
        faulthandler.dump_traceback_later(a.hang_dump, exit=True)
    cfg = from_flag(p, PPOConfig, {**a.ppo, "total_steps": a.steps})
    task, phys = from_flag(p, TaskConfig, a.task), from_flag(p, PhysicsConfig, a.physics)
    morph, gcfg = MorphologyConfig(), GenomeConfig()
    gs = [genome_json.load(g, gcfg) for g in a.genomes]
    res = ppo.train(a.seed, gs, a.env, cfg, task, phys, morph)
    print(f"trained {len(gs)} member(s) in {res.wall:.0f} s; F = {res.F}")
    configs = {"ppo": cfg, "task": task, "physics": phys, "morphology": morph, "genome": gcfg}
    paths = ppo.save_result(a.out, res, gs, a.env, configs)
    rows = []
    for path in paths:
        g, conf, act = policy_io.load_policy(path)
        t0 = time.perf_counter()
        env = pursuit.for_genome(a.env, g, task, phys, morph)
        r = policy_io.evaluate(env, act, a.episodes, a.seed + 1000)
        r.update(member=path.name, eval_seconds=time.perf_counter() - t0)
        rows.append(r)
        print(json.dumps(r))
    atomic_write_text(a.out / "eval.json", json.dumps({
        "command": "python scripts/train_ppo.py " + " ".join(map(str, a.genomes)) +
                   f" --env {a.env} --steps {a.steps} --seed {a.seed} --episodes {a.episodes}"
                   + "".join(f" --{k} '{json.dumps(v)}'" for k, v in
                             (("ppo", a.ppo), ("task", a.task), ("physics", a.physics)) if v),
        "ppo": dataclasses.asdict(cfg), "task": dataclasses.asdict(task),
        "physics": dataclasses.asdict(phys), "device": str(jax.devices()[0].device_kind), "train_wall_s": res.wall, "F": [float(x) for x in res.F],
        "eval": rows}, indent=1))
