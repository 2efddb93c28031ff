"""``spacemod sweep``: several evolutions (algorithms x seeds) trained together.

On an accelerator the PPO step is bound by the latency of its kernels, not by
their arithmetic (BENCHMARKS.md), so training the children of nine runs in one
population program costs little more than training one run's. A sweep
advances its runs in lockstep, one generation each per step, and trains all
their children in one call of the inner loop; each member gets the key it
would get in a run of its own, so a run's records do not depend on which
other runs shared its program (up to floating-point round-off of the wider
batch).

SWEEP/
  sweep.json        format, the base configuration, the algorithms and the seeds
  <algo>-seed<k>/   one ordinary run directory per run (spacemod report reads
                    it; spacemod evolve --resume continues it alone)
  summary.json      per algorithm, over the seeds: final best and mean fitness;
                    the best body's policy on fresh episodes (written at the end)
  comparison.md     the same beside the paper's figures, and whether the
                    algorithms rank as in the paper (written at the end)
  plots/            fitness_<env>.png (the first algorithm, seed spread),
                    bodies_<env>.png (each algorithm's best body, paper Fig. 11)
                    and frameworks_<env>.png (every algorithm, paper Fig. 12)

What the runs share (environment, PPO, task, physics, morphology, sizes) is
one compiled program; only the algorithm and the seed differ.

A group trains the sweeps of both environments in one program (FEEnv and
MEEnv bodies side by side, each member stepping its own evader), which on a
GPU costs little more than the larger sweep alone:

GROUP/
  sweep.json        format, the base configuration (its environment is the
                    first part's), the seeds, and each environment's algorithms
  <env>/            one ordinary sweep directory per environment, the same
                    configuration but the environment
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from spacemod_mjx import evolve
from spacemod_mjx.config import ALGORITHM_NAMES, ALGORITHMS, EvolveConfig
from spacemod_mjx.io import atomic_write_text

SWEEP_FORMAT = "spacemod-sweep/1"
GROUP_FORMAT = "spacemod-sweep-group/1"


@dataclasses.dataclass(frozen=True)
class Part:
    """One environment's sweep: its base config, algorithms, seeds and directory."""

    base: EvolveConfig
    algos: tuple[str, ...]
    seeds: tuple[int, ...]
    out: Path


def run_name(algo: str, seed: int) -> str:
    return f"{algo}-seed{seed}"


def plan(base: EvolveConfig, algos: Sequence[str], seeds: Sequence[int]) -> dict[str, EvolveConfig]:
    """The runs of a sweep: name -> config, algorithm-major."""
    if not algos or not seeds:
        raise evolve.RunError("a sweep needs at least one algorithm and one seed")
    for a in algos:
        if a not in ALGORITHMS:
            raise evolve.RunError(f"unknown algorithm {a!r} (expected one of {', '.join(ALGORITHMS)})")
    for what, items in (("algorithm", algos), ("seed", seeds)):
        if len(set(items)) != len(items):
            raise evolve.RunError(f"a {what} is given twice: {', '.join(map(str, items))}")
    return {run_name(a, s): dataclasses.replace(base, algo=a, seed=int(s)) for a in algos for s in seeds}


def lockstep(steppers: dict, evaluator: evolve.Evaluator,
             started: Callable[[], None] | None = None, envs: dict | None = None) -> dict:
    """Drive :func:`evolve.generations` generators together: at each step every
    unfinished run's request goes into one :func:`evolve.evaluate_many` call.
    ``started`` is called once every run has begun (passed its resume checks).
    ``envs``: each run's environment (None: the evaluator's own). Returns
    each run's final State."""
    pending, final = {}, {}

    def advance(name, value=None):
        try:
            pending[name] = steppers[name].send(value)
        except StopIteration as stop:
            pending.pop(name, None)
            final[name] = stop.value

    for name in steppers:
        advance(name)
    if started is not None:
        started()
    while pending:
        names = list(pending)
        per_run = None if envs is None else [envs[n] for n in names]
        for name, ev in zip(names, evolve.evaluate_many(evaluator, [pending[n] for n in names], per_run)):
            advance(name, ev)
    return final


def _sweep_json(base: EvolveConfig, algos, seeds) -> dict:
    return {"format": SWEEP_FORMAT, "algos": list(algos), "seeds": [int(s) for s in seeds],
            "base": evolve.resolved_config(base)}


def load(out: Path) -> tuple[EvolveConfig, list[str], list[int]]:
    """(base config, algorithms, seeds) of a sweep directory, or RunError."""
    path = Path(out) / "sweep.json"
    if not path.is_file():
        raise evolve.RunError(f"{out}: not a sweep directory (no sweep.json)")
    try:
        saved = json.loads(path.read_text())
    except json.JSONDecodeError:
        raise evolve.RunError(f"{path}: corrupted (not JSON)") from None
    if not isinstance(saved, dict) or saved.get("format") != SWEEP_FORMAT:
        found = saved.get("format") if isinstance(saved, dict) else None
        raise evolve.RunError(f"{out}: made by another version of spacemod (format {found!r}, "
                              f"expected {SWEEP_FORMAT!r})")
    try:
        base = evolve.config_from_dict(saved["base"]["config"])
        return base, [str(a) for a in saved["algos"]], [int(s) for s in saved["seeds"]]
    except (KeyError, TypeError, ValueError) as e:
        raise evolve.RunError(f"{path}: unusable ({e})") from None


def run(base: EvolveConfig, algos: Sequence[str], seeds: Sequence[int], out, evaluator: evolve.Evaluator,
        resume: bool = False, log: Callable[[str], None] = print, write: bool = True) -> dict[str, evolve.State]:
    """Run (or resume) every (algorithm, seed) of a sweep into ``out``; returns name -> final State.

    ``write``: False for every process of a cluster but the first, as for
    :func:`evolve.run`: it trains the same generations and writes nothing.
    """
    part = Part(base, tuple(algos), tuple(int(s) for s in seeds), Path(out))
    if resume:
        load(part.out)      # a lone sweep resumes only from its own sweep.json
    return run_parts([part], evaluator, resume, log, write)[0]


def run_parts(parts: Sequence[Part], evaluator: evolve.Evaluator, resume: bool = False,
              log: Callable[[str], None] = print, write: bool = True,
              extended: Callable[[], None] | None = None) -> list[dict[str, evolve.State]]:
    """Run (or resume) several sweeps in lockstep, their inner loops merged
    into one call per generation; the parts' environments may differ. Returns
    per part: name -> final State. A part not yet begun (a group killed while
    it was being made) starts afresh on resume. ``extended`` is called after
    the parts' sweep.json files are rewritten for a new number of
    generations (once every run has accepted it)."""
    steppers, envs, rewrites = {}, {}, []
    for k, part in enumerate(parts):
        runs = plan(part.base, part.algos, part.seeds)
        begun = resume and (part.out / "sweep.json").is_file()
        if begun:
            saved_base, *saved_runs = load(part.out)
            # As for one run, the number of generations may change on resume.
            if (dataclasses.replace(saved_base, generations=part.base.generations), *saved_runs) != \
                    (part.base, list(part.algos), list(part.seeds)):
                raise evolve.RunError(f"{part.out}: was made with another configuration, algorithms or seeds")
            if write and saved_base.generations != part.base.generations:
                rewrites.append(part)
        elif write:
            evolve.new_dir(part.out)
            _write_sweep_json(part)
        log(f"sweep of {len(runs)} runs ({', '.join(part.algos)} x seeds {', '.join(map(str, part.seeds))}) "
            f"on {part.base.env} in {part.out}")
        prefix = "" if len(parts) == 1 else f"{part.base.env}/"
        for name, cfg in runs.items():
            # A run the sweep was killed before starting has no config.json yet.
            started = (part.out / name / "config.json").is_file()
            steppers[k, name] = evolve.generations(
                cfg, part.out / name, resume=begun and started,
                log=lambda line, name=prefix + name: log(f"[{name}] {line}"), write=write)
            envs[k, name] = part.base.env
    # Rewritten only once every run has accepted the new number of generations.
    started = None
    if rewrites:
        def started():
            for part in rewrites:
                _write_sweep_json(part)
            if extended is not None:
                extended()
    final = lockstep(steppers, evaluator, started, envs)
    return [{name: final[k, name] for name in plan(part.base, part.algos, part.seeds)}
            for k, part in enumerate(parts)]


def _write_sweep_json(part: Part) -> None:
    atomic_write_text(part.out / "sweep.json",
                      json.dumps(_sweep_json(part.base, part.algos, part.seeds), indent=1, sort_keys=True))


# ----------------------------------------------------------------------------
# Groups: the sweeps of several environments in one program
# ----------------------------------------------------------------------------

def parse_also(items: Sequence[str]) -> dict[str, tuple[str, ...]]:
    """``ENV:ALGO[,ALGO...]`` items -> {env: algorithms}, or RunError."""
    out = {}
    for item in items:
        env, sep, algos = item.partition(":")
        if not sep or not algos or env not in ENV_NAMES:
            raise evolve.RunError(f"--also {item!r}: expected ENV:ALGO[,ALGO...] with ENV one of "
                                  f"{', '.join(sorted(ENV_NAMES))} (feenv:ega)")
        if env in out:
            raise evolve.RunError(f"--also: {env} is given twice")
        out[env] = tuple(a for a in algos.split(","))
    return out


def group(base: EvolveConfig, algos: Sequence[str], seeds: Sequence[int],
          also: dict[str, Sequence[str]], out) -> list[Part]:
    """The parts of a group: ``base.env`` with ``algos``, then each of ``also``'s
    environments with its algorithms, all with the same configuration but the
    environment, under ``out/<env>/``."""
    if base.env in also:
        raise evolve.RunError(f"--also {base.env}: that is the sweep's own environment (--env)")
    out = Path(out)
    envs = {base.env: tuple(algos), **{e: tuple(a) for e, a in also.items()}}
    parts = [Part(dataclasses.replace(base, env=e), a, tuple(int(s) for s in seeds), out / e) for e, a in envs.items()]
    for part in parts:
        plan(part.base, part.algos, part.seeds)
    return parts


def is_group(out) -> bool:
    path = Path(out) / "sweep.json"
    try:
        return path.is_file() and json.loads(path.read_text()).get("format") == GROUP_FORMAT
    except (json.JSONDecodeError, AttributeError):
        return False


def run_group(parts: Sequence[Part], out, evaluator: evolve.Evaluator, resume: bool = False,
              log: Callable[[str], None] = print, write: bool = True) -> list[dict[str, evolve.State]]:
    """Run (or resume) the group ``parts`` (:func:`group`, :func:`load_group`)
    in ``out``; as :func:`run_parts`. GROUP/sweep.json is written before any
    part, so that a group killed while it is being made resumes (its unbegun
    parts start afresh)."""
    out = Path(out)
    if not resume and write:
        evolve.new_dir(out)
        _write_group_json(parts, out)
    return run_parts(parts, evaluator, resume, log, write,
                     extended=(lambda: _write_group_json(parts, out)) if write else None)


def _write_group_json(parts: Sequence[Part], out: Path) -> None:
    doc = {"format": GROUP_FORMAT, "seeds": list(parts[0].seeds), "base": evolve.resolved_config(parts[0].base),
           "parts": {p.base.env: list(p.algos) for p in parts}}
    atomic_write_text(out / "sweep.json", json.dumps(doc, indent=1, sort_keys=True))


def load_group(out) -> list[Part]:
    """The parts of the group directory ``out``, or RunError."""
    out = Path(out)
    path = out / "sweep.json"
    try:
        saved = json.loads(path.read_text())
        base = evolve.config_from_dict(saved["base"]["config"])
        also = {e: tuple(a) for e, a in saved["parts"].items() if e != base.env}
        return group(base, saved["parts"][base.env], saved["seeds"], also, out)
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as e:
        raise evolve.RunError(f"{path}: unusable ({e})") from None


# ----------------------------------------------------------------------------
# What a sweep found
# ----------------------------------------------------------------------------

def summarize(out, states: dict[str, evolve.State], base: EvolveConfig, algos: Sequence[str],
              seeds: Sequence[int], episodes: int = 256, eval_seed: int = 0) -> dict:
    """{env: {algo: {...}}}: per seed the final population's best and mean
    fitness; of the best body over the seeds, its run and id and (unless
    ``episodes`` is 0) its trained policy's success rate and fuel on
    ``episodes`` fresh episodes."""
    out = Path(out)
    result = {}
    for algo in algos:
        names = [run_name(algo, s) for s in seeds]
        stats = [evolve.best_and_mean(states[n].scores.fitness) for n in names]
        entry = {"seeds": [int(s) for s in seeds],
                 "final_best_fitness": [_num(b) for b, _ in stats],
                 "final_mean_fitness": [_num(m) for _, m in stats]}
        finite = [i for i, (b, _) in enumerate(stats) if np.isfinite(b)]
        if finite:
            name = names[max(finite, key=lambda k: stats[k][0])]
            state = states[name]
            entry.update(best_run=name, best_id=int(state.ids[evolve.best_index(state.scores.fitness)]))
            if episodes > 0:
                entry.update(_policy_outcome(out / name / "best" / "policy", episodes, eval_seed))
        result[algo] = entry
    return {base.env: result}


def _num(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _policy_outcome(policy: Path, episodes: int, seed: int) -> dict:
    from spacemod_mjx import policy_io
    from spacemod_mjx.envs import pursuit

    if not (policy / "policy.json").is_file():
        return {"best_success_rate": None, "best_fuel_used": None, "best_ended": None, "best_closest_failure": None,
                "eval_episodes": 0}
    g, conf, act = policy_io.load_policy(policy)
    env = pursuit.for_genome(conf["env"], g, conf["task"], conf["physics"], conf["morphology"])
    r = policy_io.evaluate(env, act, episodes, seed)
    return {"best_success_rate": r["success_rate"], "best_fuel_used": r["mean_fuel_used"],
            "best_capture_time": r["mean_capture_time"], "best_ended": r["ended"],
            "best_closest_failure": r["median_closest_failure"], "eval_episodes": episodes, "eval_seed": seed}


def write_summary(out, summary: dict, merge_into: Path | None = None) -> list[Path]:
    """SWEEP/summary.json, and the same entries merged (by environment) into
    ``merge_into``, which may hold other environments' results already."""
    out = Path(out)
    text = lambda d: json.dumps(d, indent=1, sort_keys=True) + "\n"
    atomic_write_text(out / "summary.json", text(summary))
    written = [out / "summary.json"]
    if merge_into is not None:
        merged = {}
        if Path(merge_into).is_file():
            try:
                merged = json.loads(Path(merge_into).read_text())
            except json.JSONDecodeError:
                raise evolve.RunError(f"{merge_into}: corrupted (not JSON); not overwriting it") from None
        atomic_write_text(merge_into, text({**merged, **summary}))
        written.append(Path(merge_into))
    return written


ENV_NAMES = {"meenv": "MEEnv", "feenv": "FEEnv"}

PAPER = {
    "meenv": {"ega": (156.1, 200.7), "ga": (None, 187.1), "random": (None, 139.1)},
    "feenv": {"ega": (169.0, 318.0)},
}
"""The paper's best MA (first generation, last generation) per framework
(Luo et al. 2025, sections 4.2 and 4.3); None where it gives no figure."""


def comparison(out, base: EvolveConfig, algos: Sequence[str], seeds: Sequence[int], summary: dict) -> str:
    """A Markdown section comparing a finished sweep with the paper: per
    algorithm the best fitness of the first and the last generation over the
    seeds, the share of each seed's final population that cannot thrust (a
    search settled on bodies that stand still shows here, not in the fitness
    alone), the best body's outcome on fresh episodes, and whether the mean
    final best fitness orders the algorithms as the paper's (EGA > GA+PPO >
    Random+PPO). ``summary`` is :func:`summarize`'s."""
    from spacemod_mjx import report

    out, env = Path(out), base.env
    entries = summary[env]
    fmt = lambda x: "-" if x is None or not np.isfinite(x) else f"{x:.1f}"
    spread = lambda xs: (f"{np.mean(xs):.1f} ± {np.std(xs):.1f}" if len(xs) > 1 else fmt(xs[0])) if xs else "-"
    lines = [f"### {ENV_NAMES.get(env, env)}: {len(seeds)} seed(s) x {base.generations} generations, "
             f"P = {base.population}, {base.children} children, {base.ppo.total_steps:,} PPO steps each",
             "",
             "| framework | best, first generation (mean over seeds) | final best per seed | final best, mean ± sd "
             "| final mean, mean | final population without a thruster, per seed | best body on fresh episodes "
             "| paper best MA |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    finals, seconds, devices = {}, 0.0, set()
    for algo in algos:
        e = entries[algo]
        firsts, stuck, best = [], [], [b for b in e["final_best_fitness"] if b is not None]
        for seed in seeds:
            run_dir = out / run_name(algo, seed)
            run = report.load(run_dir)
            firsts.append(float(report.fitness_curves(run)[1][0]))
            stuck.append(report.share_without_thruster(run.pools[-1][1]))
            for t in evolve.read_timings(run_dir):
                seconds += t.get("train_seconds") or 0.0
                if t.get("device"):
                    devices.add(t["device"])
        finals[algo] = float(np.mean(best)) if best else float("nan")
        first_gen = [f for f in firsts if np.isfinite(f)]
        outcome = "-"
        if e.get("best_success_rate") is not None:
            ended = e.get("best_ended") or {}
            dry = f"; {ended['tank_empty']:.0%} ended with an empty tank" if ended.get("tank_empty") else ""
            outcome = (f"success {e['best_success_rate']:.2f}, fuel {e['best_fuel_used']:.2f} kg{dry} "
                       f"({e['eval_episodes']} episodes; {e['best_run']}, id {e['best_id']})")
        if e.get("retrained"):      # written by publish_reproduction where spacemod retrain was run
            r = e["retrained"]
            outcome += (f"; retrained {r['trainings']} x {r['steps']:,} steps: the kept policy "
                        f"{r['kept_success_rate']:.2f}, the trainings' mean {r['success_rate_mean']:.2f}")
        paper = PAPER.get(env, {}).get(algo)
        paper_text = "-" if paper is None else (fmt(paper[1]) if paper[0] is None else f"{paper[0]} → {paper[1]}")
        finite_means = [m for m in e["final_mean_fitness"] if m is not None]
        lines.append(f"| {ALGORITHM_NAMES[algo]} | {fmt(np.mean(first_gen) if first_gen else None)} "
                     f"| {', '.join(fmt(b) for b in e['final_best_fitness'])} | {spread(best)} "
                     f"| {fmt(np.mean(finite_means) if finite_means else None)} "
                     f"| {', '.join(f'{x:.0%}' for x in stuck)} | {outcome} | {paper_text} |")
    order = [a for a in ("ega", "ga", "random") if a in finals]
    lines.append("")
    if len(order) > 1:
        ranked = sorted(order, key=lambda a: -finals[a] if np.isfinite(finals[a]) else np.inf)
        text = " > ".join(f"{ALGORITHM_NAMES[a]} ({fmt(finals[a])})" for a in ranked)
        verdict = "the paper's order" if ranked == order else "not the paper's order (EGA > GA+PPO > Random+PPO)"
        lines.append(f"Mean final best fitness: {text}: {verdict}.")
    lines.append(f"Inner-loop wall time of all runs together: {seconds / 60:.1f} min"
                 + (f" on {', '.join(sorted(devices))}" if devices else "") + " (timings.jsonl).")
    return "\n".join(lines) + "\n"


def write_comparison(out, base: EvolveConfig, algos: Sequence[str], seeds: Sequence[int], summary: dict) -> Path:
    """SWEEP/comparison.md (:func:`comparison`)."""
    path = Path(out) / "comparison.md"
    atomic_write_text(path, comparison(out, base, algos, seeds, summary))
    return path


def plot(out, base: EvolveConfig, algos: Sequence[str], seeds: Sequence[int]) -> list[Path]:
    """SWEEP/plots/fitness_<env>.png (the first algorithm's seeds),
    bodies_<env>.png (each algorithm's final best body over its seeds, paper
    Fig. 11) and, with several algorithms, frameworks_<env>.png (Fig. 12)."""
    from spacemod_mjx import report

    out = Path(out)
    runs = {a: [report.load(out / run_name(a, s)) for s in seeds] for a in algos}
    env = base.env
    written = [out / "plots" / f"fitness_{env}.png"]
    (out / "plots").mkdir(exist_ok=True)
    first = algos[0]
    name = ALGORITHM_NAMES[first]
    report.plot_frameworks(runs[first], written[0], [name] * len(seeds), f"{env}: {name}, {len(seeds)} seed(s)")
    finals = {a: max((r.best() for r in rs), key=lambda rec: evolve.record_fitness([rec])[0]) for a, rs in runs.items()}
    written.append(out / "plots" / f"bodies_{env}.png")
    report.plot_bodies([(ALGORITHM_NAMES[a], rec) for a, rec in finals.items()], base.morphology, written[-1])
    if len(algos) > 1:
        written.append(out / "plots" / f"frameworks_{env}.png")
        every = [r for a in algos for r in runs[a]]
        report.plot_frameworks(every, written[-1], None, f"{env}: {len(seeds)} seed(s) each")
    return written
