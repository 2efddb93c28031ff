"""The host's main share of a generation: compiling and batching its bodies' models.

    python scripts/bench_host_models.py runs/paper --generations 20 26
    python scripts/bench_host_models.py --random 192

With ``--random N`` it draws N random valid genomes (all new, as a first
generation is) and times, twice, ``mjcf.batch_models`` against compiling each
body through ``mjx.put_model`` (``mjcf.stack_models``), the kept models
emptied before each. Otherwise:

Reads every run's generations.jsonl under RUNS (a run, a sweep or a sweep
group: any folder below it that holds one) and gathers each generation's
genomes over the runs, as a sweep group trains them in one program. Then,
generation after generation in one process, as an evolution calls it, it
times ``mjcf.batch_models`` (which keeps each compiled genome, so a genome
met again is not compiled again) against compiling every body afresh
(``mjcf.stack_models`` of each genome's ``padded_model``), the two side by
side so that both see the machine in the same state. The generations before
FIRST are batched first, untimed, to fill the kept models as the run had.
"""

import argparse
import collections
import json
import time
from pathlib import Path

import numpy as np

from spacemod_mjx import evolve, genome_json, mjcf


def generations(runs: Path) -> tuple[dict[int, list], object]:
    """({generation: genomes of every run under ``runs``}, the first run's config)."""
    files = sorted(runs.rglob("generations.jsonl"))
    if not files:
        raise SystemExit(f"bench_host_models: no generations.jsonl under {runs}")
    genomes = collections.defaultdict(list)
    for path in files:
        for line in path.read_text().splitlines():
            record = json.loads(line)
            genomes[record["generation"]].append(genome_json.from_json(record["genome"]))
    return genomes, evolve.load_config(files[0].parent, evolve.READABLE_FORMATS)


def random_bodies(n: int) -> None:
    import jax

    from spacemod_mjx import operators
    from spacemod_mjx.config import GenomeConfig

    cfg = GenomeConfig()
    k1, k2 = jax.random.split(jax.random.key(0))
    pop, ok = operators.random_genomes(jax.random.split(k1, n), jax.random.randint(k2, (n,), 2, cfg.max_modules + 1),
                                       cfg)
    genomes = mjcf._genome_list(pop)
    mjcf.batch_models(genomes[:2])      # compile the batching's own small programs first
    for _ in range(2):
        mjcf._HOST_MODELS.clear()
        fresh = cpu_seconds(lambda: mjcf.stack_models([mjcf.padded_model(g, cfg.max_modules) for g in genomes]))
        mjcf._HOST_MODELS.clear()
        kept = cpu_seconds(lambda: mjcf.batch_models(genomes))
        print(f"{n} new bodies: through mjx.put_model {fresh:.2f} s, batch_models {kept:.2f} s (CPU)")


def cpu_seconds(fn) -> float:
    # CPU time rather than wall time: the steadier figure on a shared machine.
    start = time.process_time()
    fn()
    return time.process_time() - start


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=Path, nargs="?")
    p.add_argument("--generations", type=int, nargs=2, metavar=("FIRST", "LAST"), default=None,
                   help="the range to time (default: all)")
    p.add_argument("--random", type=int, metavar="N", help="time N random new bodies instead of a run's")
    a = p.parse_args()
    if a.random:
        random_bodies(a.random)
        raise SystemExit(0)
    if a.runs is None:
        p.error("give RUNS or --random N")
    gens, cfg = generations(a.runs)
    first, last = a.generations or (min(gens), max(gens))
    slots, morph, phys = cfg.genome.max_modules, cfg.morphology, cfg.physics
    kept = lambda g: mjcf.batch_models(gens[g], morph, phys, max_modules=slots)
    fresh = lambda g: mjcf.stack_models([mjcf.padded_model(x, slots, morph, phys) for x in gens[g]])
    for g in sorted(gens):
        if g < first:
            kept(g)
    rows = []
    for g in range(first, last + 1):
        rows.append((cpu_seconds(lambda: fresh(g)), cpu_seconds(lambda: kept(g))))
        distinct = len({json.dumps(genome_json.to_json(x)) for x in gens[g]})
        print(f"generation {g}: {len(gens[g])} bodies, {distinct} distinct: every body compiled "
              f"{rows[-1][0]:.2f} s, kept models {rows[-1][1]:.2f} s (CPU)")
    med = np.median(rows, axis=0)
    print(f"median {med[0]:.2f} s a generation compiling every body, {med[1]:.2f} s with the kept models")
