"""How a trained policy's evaluation episodes unfold, step by step: when the
fuel goes, how near the predicted miss comes, what the return is made of, and
how the captured episodes differ from the others.

    python scripts/episode_anatomy.py runs/six_meenv/member_0 --episodes 256 --seed 1000
    python scripts/episode_anatomy.py assets/genomes/paper_fig1.json --env meenv --episodes 256

The episodes are those of ``policy_io.evaluate`` with the same seed, so with
``--seed`` = the training seed + 1000 they are the ones in train_ppo.py's
eval.json. A genome file instead of a checkpoint flies the hand-made coast
law (``reference.py``) on the default task. Prints one block per group
(captured, not captured); ``--json`` writes the same figures to a file.

The return's terms add up to the mean return: the success bonus and the
boundary penalty, the thrust cost, and the shaping (the rest). The shaping
telescopes to w_distance times the predicted miss at the start minus that at
the end, so a failed episode's end miss weighs on its return.
"""

import argparse
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import genome_json, policy_io, reference
from spacemod_mjx.config import TaskConfig, from_flag, json_object
from spacemod_mjx.envs import pursuit
from spacemod_mjx.io import atomic_write_text

SMALL_DEMAND = 0.25
"""A step whose largest axis demand is under this fraction of full thrust is a small correction."""


def records(env, control, episodes: int, seed: int) -> dict:
    """Per-step records [episodes, T] of fresh episodes of ``env`` under
    ``control(state) -> action [3]``: alive (the step belongs to the
    episode), success, fuel used kg, the predicted miss m and its time to go
    s before the step, the predicted miss after it, the separation m after it
    (MEEnv's evader has spent its fuel 300 s in), the largest axis demand of
    the step's action, and the step's reward with two of its terms (success
    bonus minus boundary penalty, and the thrust cost)."""
    task = env.task
    miss = lambda obs: jnp.linalg.norm(obs[pursuit.MISS]) * task.start_distance

    def episode(key):
        s = env.reset(key)

        def one(c, _):
            s, done = c
            a = control(s)
            s2 = env.step(s, a)
            impulse = s2.pipeline_state.impulse - s.pipeline_state.impulse
            return (s2, jnp.maximum(done, s2.done)), {
                "alive": 1.0 - done, "success": s2.metrics["success"], "fuel": s2.metrics["fuel_used"],
                "miss": miss(s.obs), "miss_after": miss(s2.obs),
                "time_to_go": s.obs[27] * task.shaping_horizon, "distance": s2.metrics["distance"],
                "demand": jnp.max(jnp.abs(env.demand(a))), "reward": s2.reward,
                "bonus": task.success_reward * s2.metrics["success"] - task.boundary_penalty * s2.metrics["out_of_bounds"],
                "thrust_cost": task.w_thrust * impulse / env.phys.burn_time}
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
    terms = {k: (np.where(alive, r[k], 0.0)).sum(1) for k in ("reward", "bonus", "thrust_cost")}
    last = alive.sum(1) - 1                                      # every episode has its first step
    end_miss = r["miss_after"][np.arange(alive.shape[0]), last]
    out = {"episodes": int(alive.shape[0]), "success_rate": float(captured.mean()),
           "mean_return": float(terms["reward"].mean())}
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
            "predicted_miss_at_start_m": med(r["miss"][group][:, 0]),
            "predicted_miss_at_end_m": med(end_miss[group]),
            "mean_return": float(terms["reward"][group].mean()),
            "mean_return_success_and_boundary": float(terms["bonus"][group].mean()),
            "mean_return_thrust": float(-terms["thrust_cost"][group].mean()),
            "mean_return_shaping": float((terms["reward"] - terms["bonus"] + terms["thrust_cost"])[group].mean()),
        }
    return out


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policy", type=Path, help="a checkpoint (DIR/member_<i>) written by train_ppo.py or spacemod "
                   "train, or a genome JSON file to fly with the coast law")
    p.add_argument("--env", default=None, choices=list(pursuit.ENVS), help="for a genome file (default meenv)")
    p.add_argument("--task", type=json_object, default={}, help="for a genome file: TaskConfig overrides as JSON")
    p.add_argument("--episodes", type=int, default=256)
    p.add_argument("--seed", type=int, default=1000, help="evaluation key (train_ppo.py uses its seed + 1000)")
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    a = p.parse_args()
    law = a.policy.suffix == ".json"
    if not law and (a.env or a.task):
        p.error("--env and --task are for a genome file; a checkpoint flies with the env and task it was trained on")
    a.env = a.env or "meenv"
    try:
        if law:
            env = pursuit.for_genome(a.env, genome_json.load(a.policy), from_flag(p, TaskConfig, a.task))
            control = lambda s: env.action_for(reference.action(env, s.pipeline_state))
        else:
            g, conf, act = policy_io.load_policy(a.policy)
            env = pursuit.for_genome(conf["env"], g, conf["task"], conf["physics"], conf["morphology"])
            control = lambda s: act(s.obs)
    except (policy_io.PolicyError, genome_json.GenomeError) as e:
        p.error(str(e))
    result = anatomy(records(env, control, a.episodes, a.seed), env.task.d_work)
    print(f"{a.policy}{' (coast law, ' + a.env + ')' if law else ''}: {result['episodes']} episodes, "
          f"success {result['success_rate']:.3f}, mean return {result['mean_return']:.1f}")
    for name in ("captured", "not_captured"):
        print(f"  {name.replace('_', ' ')}:")
        for k, v in (result[name] or {}).items():
            print(f"    {k:40s} {v if isinstance(v, int) or v is None else round(v, 3)}")
    if a.json:
        task = f" --task '{json.dumps(a.task)}'" if law and a.task else ""
        command = (f"python scripts/episode_anatomy.py {a.policy}{' --env ' + a.env if law else ''}{task} "
                   f"--episodes {a.episodes} --seed {a.seed}")
        atomic_write_text(a.json, json.dumps({"command": command, **result}, indent=1))
