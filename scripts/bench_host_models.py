"""The host's share of a generation: compiling and batching its bodies' models.

    python scripts/bench_host_models.py runs/paper --generations 20 26

Reads every run's generations.jsonl under RUNS (a run, a sweep or a sweep
group: any folder below it that holds one), gathers each generation's
genomes over the runs, as a sweep group trains them in one program, and
times ``ppo.population_setup`` on them (what a generation's timings.jsonl
row calls ``setup_seconds``) generation after generation in one process, as
an evolution calls it. A genome met again is served from the
models kept by earlier calls; ``--fresh`` empties them before each
generation, to time compiling every body.
"""

import argparse
import collections
import json
import time
from pathlib import Path

import numpy as np

from spacemod_mjx import evolve, genome_json, mjcf, ppo


def generations(runs: Path) -> tuple[dict[int, list], dict[int, list], object]:
    """({generation: genomes of every run under ``runs``}, {generation: their
    environments}, the first run's config), in the runs' path order."""
    files = sorted(runs.rglob("generations.jsonl"))
    if not files:
        raise SystemExit(f"bench_host_models: no generations.jsonl under {runs}")
    genomes, envs = collections.defaultdict(list), collections.defaultdict(list)
    for path in files:
        env = evolve.load_config(path.parent).env
        for line in path.read_text().splitlines():
            record = json.loads(line)
            genomes[record["generation"]].append(genome_json.from_json(record["genome"]))
            envs[record["generation"]].append(env)
    return genomes, envs, evolve.load_config(files[0].parent)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=Path)
    p.add_argument("--generations", type=int, nargs=2, metavar=("FIRST", "LAST"), default=None,
                   help="the range to time (default: all)")
    p.add_argument("--fresh", action="store_true", help="compile every body, keeping none between generations")
    a = p.parse_args()
    gens, envs, cfg = generations(a.runs)
    first, last = a.generations or (min(gens), max(gens))
    setup = lambda g: ppo.population_setup(gens[g], envs[g], cfg.task, cfg.physics, cfg.morphology)
    # JAX's start-up and first compilations, not timed: on the generation
    # before, whose models an evolution would have kept, where there is one.
    setup(first - 1 if first - 1 in gens else first)
    if first - 1 not in gens:
        mjcf._HOST_MODELS.clear()
    walls = []
    for g in range(first, last + 1):
        if a.fresh:
            mjcf._HOST_MODELS.clear()
        start = time.perf_counter()
        setup(g)
        walls.append(time.perf_counter() - start)
        distinct = len({json.dumps(genome_json.to_json(x)) for x in gens[g]})
        print(f"generation {g}: {len(gens[g])} bodies, {distinct} distinct, {walls[-1]:.2f} s")
    print(f"median {np.median(walls):.2f} s a generation ({'fresh' if a.fresh else 'kept models'})")
