"""``spacemod pack``: a small copy of a run or a sweep (or group) that resumes and reports.

A run keeps every trained policy under ``policies/<id>/`` (about 0.1 MB each
at the paper's settings), so a paper-scale sweep of nine runs holds some 7,000
of them, most of which no figure and no resume reads. The copy keeps every
other file as it is, and of the policies only those the report flies or plots:
the first generation's best, the final best and the best few of the whole run
(``report.CURVES``, each design once), plus ``best/`` with its policy, which
the sweep's final evaluation reads. Resuming the copy continues the run
exactly as resuming the original would (the records, the checkpoints and the
de-duplication cache do not depend on the dropped policies); ``spacemod
report`` and the sweep summary draw the same figures from it.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Callable

from spacemod_mjx import evolve, report, sweep
from spacemod_mjx.io import staging_dir


def _is_run(path: Path) -> bool:
    return (path / "config.json").is_file()


def kept_policies(run_dir: Path) -> set[str]:
    """Names of the folders under RUN/policies/ that the report reads."""
    try:
        run = report.load(run_dir)
    except evolve.RunError:      # nothing evaluated yet: nothing to read
        return set()
    wanted = [run.best(run.pools[0][0]), run.best(), *report.top_records(run, report.CURVES)]
    dirs = (run.policy_dir(r) for r in wanted)
    return {d.name for d in dirs if d is not None}


def pack(src, dest, log: Callable[[str], None] = print) -> None:
    """Copy the run or sweep directory ``src`` to ``dest`` (new, or an empty
    folder), leaving out the policies no report reads. The copy is built in a
    hidden folder beside ``dest`` and renamed into place, so a stopped pack
    leaves nothing half-made. RunError (one line) for an unusable source or
    destination."""
    src, dest = Path(src), Path(dest)
    if not src.is_dir():
        raise evolve.RunError(f"{src}: no such directory")
    is_sweep = (src / "sweep.json").is_file()
    if not is_sweep and not _is_run(src):
        raise evolve.RunError(f"{src}: neither a run (config.json) nor a sweep (sweep.json) directory")
    if dest.exists() and (not dest.is_dir() or any(dest.iterdir())):
        raise evolve.RunError(f"{dest}: already exists and is not an empty directory")
    if dest.resolve().is_relative_to(src.resolve()):
        raise evolve.RunError(f"{dest}: is inside {src}")
    runs = [src]
    if is_sweep:
        # A group holds each environment's sweep one level down.
        within = src.glob("*/*") if sweep.is_group(src) else src.iterdir()
        runs = [d for d in sorted(within) if d.is_dir() and _is_run(d)]
    keep = {run / "policies": kept_policies(run) for run in runs}
    counts = {"kept": 0, "left out": 0}

    def ignore(folder: str, names: list[str]) -> list[str]:
        skip = [n for n in names if n.startswith(".")]          # another process's unfinished writes
        wanted = keep.get(Path(folder))
        if wanted is not None:
            out = [n for n in names if n not in wanted and n not in skip]
            counts["kept"] += len(names) - len(skip) - len(out)
            counts["left out"] += len(out)
            skip += out
        return skip

    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = staging_dir(dest.parent, dest.name)
    try:
        shutil.copytree(src, tmp, ignore=ignore, dirs_exist_ok=True)
        if dest.exists():
            dest.rmdir()
        os.replace(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    size = sum(f.stat().st_size for f in dest.rglob("*") if f.is_file())
    log(f"packed {src} into {dest}: {size / 1e6:.1f} MB, {counts['kept']} policies kept, {counts['left out']} left out")
