"""Our population trainer (P = 1) against brax's own ppo.train: same env, same
hyper-parameters, same seeds, the same evaluation.

    python scripts/compare_brax.py assets/genomes/six_thrusters.json --env feenv --seeds 0 1 2 \
        --steps 40960 --evals 9 --task '{"start_distance": 5000}' \
        --ppo '{"num_envs": 32, "unroll_length": 16, "num_minibatches": 4, "num_epochs": 4, "updates_per_chunk": 10}' \
        --out results/compare_brax_5km.json --plot docs/figures/compare_brax_5km.png

At ``--evals`` evenly spaced points of each run, the deterministic policy of
either trainer runs the same ``--episodes`` fresh episodes (one compiled
evaluator shared by both), so the two learning curves measure the same thing.
Writes both curves per seed, the final evaluations and their means.
"""

import argparse
import dataclasses
import json
import time
from pathlib import Path

import jax
import numpy as np

from spacemod_mjx import baseline, genome_json, policy_io, ppo
from spacemod_mjx.config import GenomeConfig, MorphologyConfig, PPOConfig, PhysicsConfig, TaskConfig, from_flag, json_object
from spacemod_mjx.envs import pursuit
from spacemod_mjx.io import atomic_write_text


def make_evaluator(env, cfg: PPOConfig, episodes: int, seed: int):
    """evaluate(normalizer, policy_params) -> eval report, compiled once for any parameters."""
    nets = ppo.make_networks(cfg, env.observation_size, env.action_size)
    outcomes = jax.jit(policy_io.params_outcomes(env, nets, episodes, seed))
    return lambda normalizer, policy_params: policy_io.summarize(*outcomes(normalizer, policy_params))


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for key, ax, label in (("success_rate", axes[0], "eval success rate"), ("mean_return", axes[1], "eval return")):
        for trainer, colour in (("ours", "tab:blue"), ("brax", "tab:orange")):
            for i, r in enumerate(rows):
                pts = r[trainer]["curve"]
                ax.plot([p["env_steps"] for p in pts], [p[key] for p in pts], color=colour, alpha=0.8,
                        label=f"{'spacemod (P = 1)' if trainer == 'ours' else 'brax ppo.train'}" if i == 0 else None)
        ax.set_xlabel("env steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle(f"{len(rows)} seeds each, deterministic policy, {rows[0]['ours']['final']['episodes']} episodes per point")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("genome", type=Path)
    p.add_argument("--env", default="feenv", choices=list(pursuit.ENVS))
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=PPOConfig.total_steps)
    p.add_argument("--evals", type=int, default=9, help="evaluation points per run, the start included")
    p.add_argument("--episodes", type=int, default=128)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--plot", type=Path, default=None)
    p.add_argument("--ppo", type=json_object, default={}, help="PPOConfig overrides as JSON")
    p.add_argument("--task", type=json_object, default={}, help="TaskConfig overrides as JSON")
    a = p.parse_args()
    cfg = from_flag(p, PPOConfig, {**a.ppo, "total_steps": a.steps})
    task = from_flag(p, TaskConfig, a.task)
    phys, morph = PhysicsConfig(), MorphologyConfig()
    g = genome_json.load(a.genome, GenomeConfig())
    env = pursuit.for_genome(a.env, g, task, phys, morph)
    evaluate = make_evaluator(env, cfg, a.episodes, seed=12345)
    steps = cfg.num_updates * cfg.steps_per_update
    grid = [round(i * cfg.num_updates / (a.evals - 1)) for i in range(a.evals)]

    rows = []
    for seed in a.seeds:
        ours = []
        def record(done, members):
            if done in grid or done == cfg.num_updates:
                r = evaluate(jax.tree_util.tree_map(lambda x: x[0], members.normalizer),
                             jax.tree_util.tree_map(lambda x: x[0], members.params.policy))
                ours.append({"env_steps": done * cfg.steps_per_update, **r})

        t0 = time.perf_counter()
        res = ppo.train(seed, [g], a.env, dataclasses.replace(cfg, updates_per_chunk=grid[1] - grid[0]),
                        task, phys, morph, log=None, on_chunk=record)
        ours_wall = time.perf_counter() - t0

        theirs = []
        _, brax_wall, _ = baseline.train(
            env, cfg, seed, num_evals=a.evals, run_evals=False,
            on_params=lambda step, norm, pol: theirs.append({"env_steps": step, **evaluate(norm, pol)}))
        row = {"seed": seed, "ours": {"curve": ours, "final": ours[-1], "wall_s": ours_wall},
               "brax": {"curve": theirs, "final": theirs[-1], "wall_s": brax_wall}}
        rows.append(row)
        print(f"seed {seed}: ours success {ours[-1]['success_rate']:.3f} return {ours[-1]['mean_return']:.1f} "
              f"({ours_wall:.0f} s) | brax success {theirs[-1]['success_rate']:.3f} "
              f"return {theirs[-1]['mean_return']:.1f} ({brax_wall:.0f} s)", flush=True)

    summary = {t: {k: float(np.mean([r[t]["final"][k] for r in rows])) for k in ("success_rate", "mean_return")}
               for t in ("ours", "brax")}
    for t in ("ours", "brax"):
        summary[t]["return_std"] = float(np.std([r[t]["final"]["mean_return"] for r in rows]))
    print(json.dumps(summary))
    overrides = "".join(f" --{k} '{json.dumps(v)}'" for k, v in (("ppo", a.ppo), ("task", a.task)) if v)
    atomic_write_text(a.out, json.dumps({
        "command": f"python scripts/compare_brax.py {a.genome} --env {a.env} --seeds "
                   + " ".join(map(str, a.seeds)) + f" --steps {a.steps} --evals {a.evals} --episodes {a.episodes}"
                   + overrides,
        "device": str(jax.devices()[0].device_kind), "steps_per_run": steps, "summary": summary, "runs": rows,
        "ppo": dataclasses.asdict(cfg), "task": dataclasses.asdict(task)}, indent=1))
    if a.plot:
        plot(rows, a.plot)
