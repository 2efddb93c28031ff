"""Train each run's final best body afresh, several times: the body's fitness apart from its luck.

    python scripts/retrain_best.py runs/paper --trainings 16 --out results/retrained_best/retrained.json

An individual's fitness MA holds one PPO training's draw of its reward F.
The paper's loop trains every child afresh and keeps the best MA, so a
run's final best is the best draw over every training of its best designs,
and frameworks that train more often draw more. Here each run's final best
genome is trained ``--trainings`` times from scratch with the run's own PPO,
task, physics and morphology configs, all runs in one program. MA is
recomputed from each training's F with the run's fitness weights (its
morphology terms do not depend on the training), and every trained policy
flies ``--episodes`` fresh episodes.

The arguments are run directories, sweep directories or group directories
(a sweep stands for its runs, a group for its sweeps). Per run, OUT records
the record's own draw, every training the run itself gave the same design
(same canonical form), and the fresh trainings; per environment and
algorithm, the mean over seeds of the final best as recorded and as
retrained, and the order of the algorithms by each. OUT with the suffix .md
holds the same as tables.
"""

import argparse
import dataclasses
import json
import shlex
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import evolve, fitness, genome_json, report, retrain, sweep
from spacemod_mjx.config import json_object
from spacemod_mjx.io import atomic_write_text


def run_dirs(paths) -> list[Path]:
    """The run directories that run, sweep and group directories stand for, in order."""
    runs = []
    for path in map(Path, paths):
        if sweep.is_group(path):
            runs += run_dirs(part.out for part in sweep.load_group(path))
        elif (path / "sweep.json").is_file():
            _, algos, seeds = sweep.load(path)
            runs += [path / sweep.run_name(a, s) for a in algos for s in seeds]
        else:
            runs.append(path)
    return runs


def rescored(best: retrain.Best, F) -> np.ndarray:
    """MA [K] of ``best``'s body for the rewards F [K] of K trainings (with its run's fitness weights)."""
    r = best.record
    return np.asarray(fitness.assessment(r["f_s"], r["f_c"], r["f_m"], jnp.asarray(F, jnp.float32),
                                         best.run.cfg.fitness), np.float64)


def _stats(x) -> dict:
    x = np.asarray(x, np.float64)
    x = x[np.isfinite(x)]
    if not x.size:
        return {"n": 0, "mean": None, "sd": None}
    return {"n": int(x.size), "mean": float(x.mean()), "sd": float(x.std(ddof=1)) if x.size > 1 else 0.0}


def _num(x) -> float | None:
    return float(x) if np.isfinite(x) else None


def run_entry(best: retrain.Best, F, success, reports) -> dict:
    """One run's part of OUT: F [K] and training success [K] of its K fresh
    trainings, and their policies' eval reports (None where a training failed)."""
    r = best.record
    ma = rescored(best, F)
    evals = np.array([np.nan if e is None else e["success_rate"] for e in reports])
    return {"env": best.run.cfg.env, "algo": best.run.cfg.algo, "seed": best.run.cfg.seed, "id": r["id"],
            "genome": r["genome"],
            "record": {"fitness": r["fitness"], "F": r["F"], "success_rate": r["success_rate"]},
            "design_trainings": {"F": _stats(best.design_F)},
            "retrained": {"F": [_num(x) for x in F], "fitness": [_num(x) for x in ma],
                          "training_success": [_num(x) for x in success],
                          "eval_success": [_num(x) for x in evals], "fitness_stats": _stats(ma),
                          "F_stats": _stats(F),
                          "eval_success_mean": _num(np.mean(evals[np.isfinite(evals)])) if np.isfinite(evals).any()
                          else None},
            "eval": reports}


def frameworks(runs: dict) -> dict:
    """{env: {algo: ...}}: per algorithm, the mean over its seeds of the
    final best fitness as recorded and as retrained (each seed's mean over
    its trainings, with the standard error of that mean over seeds and
    trainings), and the mean eval success; and per environment the
    algorithms in order by each."""
    out: dict = {}
    for entry in runs.values():
        out.setdefault(entry["env"], {}).setdefault(entry["algo"], []).append(entry)
    table = {}
    for env, algos in out.items():
        table[env] = {}
        for algo, entries in algos.items():
            stats = [e["retrained"]["fitness_stats"] for e in entries]
            means = [s["mean"] if s["n"] else np.nan for s in stats]
            # Each seed's mean has the variance sd^2 / K; the mean over n seeds sum(...) / n^2.
            var = [s["sd"] ** 2 / s["n"] if s["n"] else np.nan for s in stats]
            table[env][algo] = {
                "seeds": [e["seed"] for e in entries],
                "recorded_best": [e["record"]["fitness"] for e in entries],
                "retrained_best": [_num(m) for m in means],
                "recorded_best_mean": float(np.mean([e["record"]["fitness"] for e in entries])),
                "retrained_best_mean": _num(np.mean(means)),
                "retrained_best_se": _num(np.sqrt(np.sum(var)) / len(entries)),
                "eval_success_mean": _num(np.mean([np.nan if e["retrained"]["eval_success_mean"] is None
                                                   else e["retrained"]["eval_success_mean"] for e in entries]))}
        for key in ("recorded_best_mean", "retrained_best_mean"):
            value = lambda a: np.inf if table[env][a][key] is None else -table[env][a][key]
            table[env][f"order_by_{key}"] = sorted(algos, key=value)
    return table


def markdown(doc: dict) -> str:
    f = lambda x: "—" if x is None or not np.isfinite(x) else f"{x:.1f}"
    f3 = lambda x: "—" if x is None or not np.isfinite(x) else f"{x:.3f}"
    pm = lambda s: f"{f(s['mean'])} ± {f(s['sd'])} (n {s['n']})" if s["n"] else "—"
    lines = [f"Written by `{doc['command']}` ({doc['device']}; {doc['trainings']} trainings of each body, "
             f"{doc['train_wall_s']:.0f} s; {doc['episodes']} fresh episodes from episode seed "
             f"{doc['episode_seed']} for each policy).", ""]
    for env, algos in doc["frameworks"].items():
        lines += [f"### {env}", "",
                  "| run | id | recorded MA (F) | the run's own trainings of this design: F | "
                  "retrained F | retrained MA | fresh-episode success |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for name, e in doc["runs"].items():
            if e["env"] != env:
                continue
            rt = e["retrained"]
            ev = np.array([x for x in rt["eval_success"] if x is not None] or [np.nan])
            lines.append(f"| {name} | {e['id']} | {f(e['record']['fitness'])} ({f(e['record']['F'])}) | "
                         f"{pm(e['design_trainings']['F'])} | {pm(rt['F_stats'])} | {pm(rt['fitness_stats'])} | "
                         f"{f3(np.mean(ev))} ({f3(np.min(ev))}-{f3(np.max(ev))}) |")
        lines += ["", "| algorithm | final best, recorded (mean over seeds) | final best, retrained "
                  "(mean over seeds ± s.e.) | fresh-episode success |", "| --- | --- | --- | --- |"]
        for algo in algos["order_by_retrained_best_mean"]:
            a = algos[algo]
            lines.append(f"| {algo} | {f(a['recorded_best_mean'])} | {f(a['retrained_best_mean'])} ± "
                         f"{f(a['retrained_best_se'])} | {f3(a['eval_success_mean'])} |")
        lines += ["", f"Order as recorded: {' > '.join(algos['order_by_recorded_best_mean'])}; "
                      f"as retrained: {' > '.join(algos['order_by_retrained_best_mean'])}.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=Path, nargs="+", help="run, sweep or group directories")
    p.add_argument("--trainings", type=int, default=16, help="fresh trainings of each run's best body")
    p.add_argument("--seed", type=int, default=0, help="key of the trainings; member i is seed i of it")
    p.add_argument("--episodes", type=int, default=256, help="fresh episodes each trained policy flies")
    p.add_argument("--episode-seed", type=int, default=1000)
    p.add_argument("--ppo", type=json_object, default={},
                   help="PPOConfig overrides as JSON (a shorter training for a quick look)")
    p.add_argument("--out", type=Path, required=True, help="JSON file to write (and the same with .md)")
    given = sys.argv[1:] if argv is None else list(argv)
    a = p.parse_args(given)
    if a.trainings < 2 or a.episodes < 1:
        p.error("--trainings must be at least 2 and --episodes at least 1")
    try:
        bests = [retrain.best_of(report.load(r)) for r in run_dirs(a.runs)]
        configs = retrain.shared_configs(bests)
    except (evolve.RunError, genome_json.GenomeError) as e:
        print(f"retrain_best: error: {e}", file=sys.stderr)
        return 2
    try:
        configs["ppo"] = dataclasses.replace(configs["ppo"], **a.ppo)
    except (TypeError, ValueError) as e:
        e = str(e).replace("__init__()", "")
        print(f"retrain_best: error: --ppo: {e}", file=sys.stderr)
        return 2
    try:     # before training, so that an unwritable OUT does not lose it
        a.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(a.out.with_suffix(".md"), "(training)\n")
    except OSError as e:
        print(f"retrain_best: error: --out {a.out}: {e.strerror}", file=sys.stderr)
        return 2
    k = a.trainings
    print(f"training {len(bests)} bodies x {k} = {len(bests) * k} members, "
          f"{configs['ppo'].total_steps} steps each")
    res = retrain.train(a.seed, bests, k, configs)
    t0 = time.perf_counter()
    reports = retrain.evaluate(res, bests, k, configs, a.episodes, a.episode_seed)
    eval_wall = time.perf_counter() - t0
    runs = {}
    for i, b in enumerate(bests):
        part = slice(i * k, (i + 1) * k)
        runs[b.name] = run_entry(b, res.F[part], res.success_rate[part], reports[part])
    doc = {"command": "python scripts/retrain_best.py " + shlex.join(given),
           "device": str(jax.devices()[0].device_kind), "trainings": k, "seed": a.seed,
           "episodes": a.episodes, "episode_seed": a.episode_seed,
           "train_wall_s": res.wall, "eval_wall_s": eval_wall,
           "configs": {n: dataclasses.asdict(c) for n, c in configs.items()},
           "frameworks": frameworks(runs), "runs": runs}
    text = markdown(doc)
    atomic_write_text(a.out, json.dumps(doc, indent=1))
    atomic_write_text(a.out.with_suffix(".md"), text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
