"""How a trained policy's evaluation episodes unfold, step by step: when the
fuel goes, how near the predicted miss comes, and how the captured episodes
differ from the others.

    python scripts/episode_anatomy.py runs/six_meenv/member_0 --episodes 256 --seed 1000

The episodes are those of ``policy_io.evaluate`` with the same seed, so with
``--seed`` = the training seed + 1000 they are the ones in train_ppo.py's
eval.json. Prints one block per group (captured, not captured); ``--json``
writes the same figures to a file.
"""

import argparse
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import policy_io
from spacemod_mjx.envs import pursuit
from spacemod_mjx.io import atomic_write_text

SMALL_DEMAND = 0.25
"""A step whose largest axis demand is under this fraction of full thrust is a small correction."""


def records(env, act, episodes: int, seed: int) -> dict:
    """Per-step records [episodes, T] of fresh episodes of ``env`` under ``act``:
    alive (the step belongs to the episode), success, fuel used kg, the
    predicted miss m and its time to go s before the step, the separation m
    after it (MEEnv's evader has spent its fuel 300 s in), and the largest
    axis demand of the step's action."""
    task = env.task

    def episode(key):
        s = env.reset(key)

        def one(c, _):
            s, done = c
            a = act(s.obs)
            s2 = env.step(s, a)
            return (s2, jnp.maximum(done, s2.done)), {
                "alive": 1.0 - done, "success": s2.metrics["success"], "fuel": s2.metrics["fuel_used"],
                "miss": jnp.linalg.norm(s.obs[pursuit.MISS]) * task.start_distance,
                "time_to_go": s.obs[27] * task.shaping_horizon, "distance": s2.metrics["distance"],
                "demand": jnp.max(jnp.abs(env.demand(a)))}
        _, r = jax.lax.scan(one, (s, jnp.zeros(())), None, length=task.episode_steps)
        return r

    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    return jax.tree_util.tree_map(np.asarray, jax.jit(jax.vmap(episode))(keys))


def anatomy(r: dict, d_work: float) -> dict:
    """The figures of one set of :func:`records`, per group of episodes."""
    alive = r["alive"] > 0
    captured = (r["success"] * alive).max(1) > 0
    fuel = np.maximum.accumulate(np.where(alive, r["fuel"], 0.0), axis=1)      # stays at its last value
    spent = np.diff(fuel, axis=1, prepend=0.0)
    out = {"episodes": int(alive.shape[0]), "success_rate": float(captured.mean())}
    for name, group in (("captured", captured), ("not_captured", ~captured)):
        if not group.any():
            out[name] = None
            continue
        a, miss = alive[group], np.where(alive[group], r["miss"][group], np.inf)
        near = miss < d_work
        reached = near.any(1)
        first = np.argmax(near, axis=1)
        rows = np.nonzero(reached)[0]
        small = a & (r["demand"][group] < SMALL_DEMAND)
        burning = a & (spent[group] > 0)
        med = lambda x: float(np.median(x)) if np.size(x) else None
        out[name] = {
            "episodes": int(group.sum()),
            "steps": med(a.sum(1)),
            "steps_firing": med(burning.sum(1)),
            "fuel_kg": med(fuel[group][:, -1]),
            "share_of_fuel_in_small_demands": float(spent[group][small].sum() / max(spent[group].sum(), 1e-12)),
            "share_with_predicted_miss_under_d_work": float(reached.mean()),
            "smallest_predicted_miss_m": med(miss.min(1)),
            "first_step_under_d_work": med(first[reached]),
            "fuel_kg_then": med(fuel[group][rows, first[rows]]),
            "time_to_go_then_s": med(r["time_to_go"][group][rows, first[rows]]),
            "separation_at_300_s_m": med(r["distance"][group][:, 2]),
        }
    return out


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policy", type=Path, help="a checkpoint (DIR/member_<i>) written by train_ppo.py or spacemod train")
    p.add_argument("--episodes", type=int, default=256)
    p.add_argument("--seed", type=int, default=1000, help="evaluation key (train_ppo.py uses its seed + 1000)")
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    a = p.parse_args()
    try:
        g, conf, act = policy_io.load_policy(a.policy)
    except policy_io.PolicyError as e:
        p.error(str(e))
    env = pursuit.for_genome(conf["env"], g, conf["task"], conf["physics"], conf["morphology"])
    result = anatomy(records(env, act, a.episodes, a.seed), env.task.d_work)
    print(f"{a.policy}: {result['episodes']} episodes, success {result['success_rate']:.3f}")
    for name in ("captured", "not_captured"):
        print(f"  {name.replace('_', ' ')}:")
        for k, v in (result[name] or {}).items():
            print(f"    {k:40s} {v if isinstance(v, int) or v is None else round(v, 3)}")
    if a.json:
        atomic_write_text(a.json, json.dumps({"command": f"python scripts/episode_anatomy.py {a.policy} "
                                              f"--episodes {a.episodes} --seed {a.seed}", **result}, indent=1))
