"""TensorBoard events of an evolution run, rebuilt from its records.

The events are derived data: after a generation (at most once a minute
during a run, and always after its last, evolve.REDRAW_EVERY_S) the whole
log is written again from ``generations.jsonl`` into a fresh folder that then
replaces ``RUN/tensorboard/``. A resumed run therefore shows exactly the
curves of an uninterrupted one, with no repeated or missing steps, which
appending to an events file across a kill could not promise.

Scalars, with the generation as the step:

- ``fitness/best``, ``fitness/mean``: over the population after selection
  (the curves of plots/fitness.png);
- ``children/F_mean``, ``children/success_rate_mean``, ``children/fuel_used_mean``:
  over the individuals evaluated in that generation;
- ``children/train_seconds``: the wall time of that generation's inner loop (timings.jsonl);
- ``children/failed``: how many of them failed (NaN).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spacemod_mjx.io import move_into_place, staging_dir


def _mean(values):
    v = np.array([x for x in values if x is not None], np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else None


def write(run: Path, records: list[dict], population_history: list[tuple[int, np.ndarray]],
          timings: list[dict] = ()) -> Path:
    """Rewrite ``run``/tensorboard from the records; returns that folder."""
    from tensorboardX import SummaryWriter

    run = Path(run)
    dest = run / "tensorboard"
    tmp = staging_dir(run, "tensorboard")
    writer = SummaryWriter(logdir=str(tmp), flush_secs=3600)
    try:
        for g, f in population_history:
            f = f[np.isfinite(f)]
            if f.size:
                writer.add_scalar("fitness/best", float(f.max()), g)
                writer.add_scalar("fitness/mean", float(f.mean()), g)
        by_gen: dict[int, list[dict]] = {}
        for r in records:
            by_gen.setdefault(r["generation"], []).append(r)
        for g, rs in sorted(by_gen.items()):
            for name in ("F", "success_rate", "fuel_used"):
                m = _mean(r[name] for r in rs)
                if m is not None:
                    writer.add_scalar(f"children/{name}_mean", m, g)
            writer.add_scalar("children/failed", float(sum(r["F"] is None for r in rs)), g)
        for t in timings:
            writer.add_scalar("children/train_seconds", float(t["train_seconds"]), t["generation"])
    finally:
        writer.close()
    move_into_place(tmp, dest)
    return dest
