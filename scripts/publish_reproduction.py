"""Collect finished sweeps into results/: the summary and the paper's figures.

    python scripts/publish_reproduction.py runs/paper/feenv runs/paper/meenv --out results

For each sweep (made by ``spacemod sweep``, finished, so that its
summary.json exists; a group directory stands for its environments' sweeps,
in its own order) this copies its figures under the names results/
uses, runs ``spacemod report`` on the best run of the sweep's first
algorithm (for the gallery of its best bodies over the generations and the
trajectory figure) and merges every sweep's summary into OUT/summary.json.

Writes, per environment E:
    fitness_E.png       the first algorithm's best and mean fitness per
                        generation, with the seed spread (paper Fig. 7)
    frameworks_E.png    every algorithm of the sweep (Fig. 12)
    bodies_E.png        each algorithm's final best body (Fig. 11)
    gallery_E.png       the first algorithm's best body at its first,
                        middle and last generation (Fig. 6)
    best/E_RUN/         each algorithm's best body over its seeds (the one
                        summary.json evaluates): genome.json, robot.xml and,
                        where it was trained, policy/ for `spacemod eval`;
                        and retrained/ where `spacemod retrain` was run on
                        the run (summary.json then has its "retrained" entry)
and, over all sweeps:
    trajectories.png    one row per environment, in the order the sweeps are
                        given: that run's first and final best body flying
                        one episode from the same start (Fig. 8); --seed
                        picks the episode, and --capturing N the first of N
                        from it in which the final best body captures, as the
                        paper's figure shows a capture (the title says which)
    summary.json        {E: {algo: {...}}} merged over the sweeps
    comparison.md       each sweep's table beside the paper's figures, and
                        whether the algorithms rank as in the paper
"""

import argparse
import json
import shlex
import shutil
import sys
from pathlib import Path

from spacemod_mjx import evolve, report, sweep
from spacemod_mjx.io import atomic_write_text


def copy_body(run: Path, dest: Path) -> None:
    """A run's best/ (genome, MJCF, policy) to ``dest``, replacing it whole,
    with the run's retrained/ (``spacemod retrain``), where it has one, as
    ``dest``/retrained."""
    best = run / "best"
    if not (best / "genome.json").is_file():
        raise evolve.RunError(f"{best}: no best body (was the sweep copied whole, or with spacemod pack?)")
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(best, tmp)
    if (run / "retrained" / "trainings.json").is_file():
        shutil.copytree(run / "retrained", tmp / "retrained")
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)


def retrained_entry(run: Path) -> dict:
    """The summary of ``spacemod retrain RUN`` ({} if it was not run): the kept
    policy's fresh-episode success and every training's mean, with their steps."""
    path = run / "retrained" / "trainings.json"
    if not path.is_file():
        return {}
    try:
        doc = json.loads(path.read_text())
        success = [t["eval"]["success_rate"] for t in doc["trainings"] if t["eval"] is not None]
        kept = doc["trainings"][doc["kept"]]["eval"]
        return {"retrained": {"steps": doc["steps"], "trainings": len(doc["trainings"]),
                              "episodes": doc["episodes"], "episode_seed": doc["episode_seed"],
                              "kept_success_rate": kept["success_rate"], "kept_fuel_used": kept["mean_fuel_used"],
                              "success_rate_mean": sum(success) / len(success), "command": doc.get("command")}}
    except (json.JSONDecodeError, KeyError, TypeError, IndexError, ZeroDivisionError) as e:
        raise evolve.RunError(f"{path}: unusable ({e!r})") from None


def trajectory_seed(run: report.Run, seed: int, capturing: int) -> tuple[int, str]:
    """The episode seed of the trajectory figure, and its row's title. With
    ``capturing`` > 0, the first of the seeds seed .. seed + capturing - 1 in
    which the run's final best body captures, where one does."""
    policy = run.policy_dir(run.best())
    if capturing <= 0 or policy is None:
        return seed, f"{run.cfg.env}, episode seed {seed}"
    last = seed + capturing - 1
    found = report.first_capture(report.episodes(policy), range(seed, last + 1))
    if found is None:
        return seed, f"{run.cfg.env}, episode seed {seed} (the final best captures in none of seeds {seed}-{last})"
    return found, f"{run.cfg.env}, episode seed {found} (the first from {seed} in which the final best captures)"


def publish(sweep_dir: Path, out: Path, seed: int, capturing: int = 0) -> tuple[str, dict, str, Path | None, str]:
    """Copy one sweep's figures into ``out``; returns (env, its summary entry,
    its comparison with the paper, the saved trajectories of its best run or
    None, their title)."""
    base, algos, seeds = sweep.load(sweep_dir)
    env = base.env
    path = sweep_dir / "summary.json"
    if not path.is_file():
        raise evolve.RunError(f"{sweep_dir}: no summary.json (the sweep has not finished; "
                              f"spacemod sweep --resume {sweep_dir})")
    summary = json.loads(path.read_text())[env]
    for algo in algos:
        if "best_run" in summary[algo]:
            summary[algo].update(retrained_entry(sweep_dir / summary[algo]["best_run"]))
    for name in (f"fitness_{env}.png", f"frameworks_{env}.png", f"bodies_{env}.png"):
        if (sweep_dir / "plots" / name).is_file():
            shutil.copyfile(sweep_dir / "plots" / name, out / name)
    for algo in algos:
        if "best_run" in summary[algo]:
            name = summary[algo]["best_run"]
            copy_body(sweep_dir / name, out / "best" / f"{env}_{name}")
    best = summary[algos[0]].get("best_run") or sweep.run_name(algos[0], seeds[0])
    run = report.load(sweep_dir / best)
    seed, title = trajectory_seed(run, seed, capturing)
    report.report(run, seed=seed, log=lambda line: print(f"{env}: {line}"))
    shutil.copyfile(run.path / "plots" / "gallery.png", out / f"gallery_{env}.png")
    tracks = run.path / "plots" / "trajectories.npz"
    return (env, summary, sweep.comparison(sweep_dir, base, algos, seeds, {env: summary}),
            tracks if tracks.is_file() else None, title)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweeps", type=Path, nargs="+", help="finished sweep directories")
    p.add_argument("--out", type=Path, default=Path("results"))
    p.add_argument("--seed", type=int, default=0, help="episode seed of the trajectory figures")
    p.add_argument("--capturing", type=int, default=0, metavar="N",
                   help="fly, per environment, the first of the N episode seeds from --seed in which the "
                        "final best body captures (the figure's title says so); 0: --seed itself")
    given = sys.argv[1:] if argv is None else list(argv)     # written beside the tables as the command
    args = p.parse_args(given)
    args.out.mkdir(parents=True, exist_ok=True)
    merged, sections, rows = {}, [], []
    try:
        dirs = []
        for s in args.sweeps:
            dirs += [part.out for part in sweep.load_group(s)] if sweep.is_group(s) else [s]
        for s in dirs:
            env, entry, section, tracks, title = publish(s, args.out, args.seed, args.capturing)
            if env in merged:
                raise evolve.RunError(f"{s}: a second sweep on {env}")
            merged[env] = entry
            sections.append(section)
            if tracks is not None:
                rows.append((title, report.load_tracks(tracks)))
    except evolve.RunError as e:
        print(f"publish_reproduction: error: {e}", file=sys.stderr)
        return 2
    if rows:
        report.plot_trajectories(rows, args.out / "trajectories.png")
    atomic_write_text(args.out / "summary.json", json.dumps(merged, indent=1, sort_keys=True) + "\n")
    atomic_write_text(args.out / "comparison.md",
                      "## Our sweeps beside the paper\n\nWritten by `python scripts/publish_reproduction.py "
                      + shlex.join(given) + "`.\n\n" + "\n".join(sections))
    print(f"wrote {args.out}/summary.json and comparison.md ({', '.join(merged)}) and the figures beside them")
    return 0


if __name__ == "__main__":
    sys.exit(main())
