"""How the cost of a control step grows with P bodies and N envs per body.

    python scripts/bench_scaling.py --population 1 4 16 --envs 8 32 128 --out results/scaling_cpu.json
    python scripts/bench_scaling.py --plot results/scaling.png --inputs results/scaling_cpu.json results/scaling_h100.json

The first form measures every P x N (random actions, as bench_physics.py) and
writes one JSON object with a row per shape; the second draws any such files
on one figure: milliseconds per control step and env steps/s against P x N.
"""

import argparse
import json
from pathlib import Path

from spacemod_mjx.io import atomic_write_text, save_figure


def measure(populations, envs, steps: int, seed: int, out: Path | None = None) -> dict:
    """Every P x N in turn; ``out`` is rewritten after each shape, so a run cut
    short by a time limit keeps the shapes it finished."""
    from spacemod_mjx.benchmarks import env_throughput

    rows = []
    for p in populations:
        for n in envs:
            r = env_throughput(p, n, steps, seed, repeats=2)
            rows.append({"population": p, "envs": n, "ms_per_step": 1e3 * r["seconds"] / steps,
                         "env_steps_per_s": r["env_steps_per_s"], "compile_s": r["first_call_seconds"],
                         "all_finite": r["all_finite"]})
            print(json.dumps(rows[-1]), flush=True)
            result = {"device": r["device"], "backend": r["backend"], "control_steps": steps, "rows": rows}
            if out:
                atomic_write_text(out, json.dumps(result, indent=1) + "\n")
    return result


def plot(files, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a_ms, a_sps) = plt.subplots(1, 2, figsize=(10, 3.8), dpi=120)
    for k, path in enumerate(files):
        data = json.loads(Path(path).read_text())
        for j, p in enumerate(sorted({r["population"] for r in data["rows"]})):
            rows = sorted((r for r in data["rows"] if r["population"] == p), key=lambda r: r["envs"])
            x = [p * r["envs"] for r in rows]
            style = dict(color=f"C{k}", marker="os^Dv"[j % 5], ls="-", label=f"{data['device']}, P = {p}")
            a_ms.plot(x, [r["ms_per_step"] for r in rows], **style)
            a_sps.plot(x, [r["env_steps_per_s"] for r in rows], **style)
    for ax, label in ((a_ms, "ms per control step"), (a_sps, "env steps / s")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("envs in the batch (P x N)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="both")
    a_sps.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--population", type=int, nargs="+", default=[1, 16, 64])
    ap.add_argument("--envs", type=int, nargs="+", default=[64, 256, 2048])
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, help="JSON of the measurement")
    ap.add_argument("--plot", type=Path, help="draw --inputs (or this measurement) into this PNG")
    ap.add_argument("--inputs", type=Path, nargs="*", default=[])
    a = ap.parse_args()
    inputs = list(a.inputs)
    if not inputs:
        measure(a.population, a.envs, a.steps, a.seed, a.out)
        if a.out:
            inputs = [a.out]
    if a.plot and inputs:
        plot(inputs, a.plot)
