"""``spacemod evolve``: the outer loop as an application with a run directory.

RUN/
  config.json          the resolved configuration and versions
  generations.jsonl    one record per evaluated individual (the same bytes for the
                       same seed, config and device: nothing in it is a wall time)
  timings.jsonl        wall time and env steps/s of each generation's inner loop
  checkpoints/         gen_NNNN.npz, one per generation, written atomically
  best/                genome.json, robot.xml and policy/ of the best individual so far
  policies/<id>/       every trained policy (spacemod eval / simulate --policy read
                       them) and its learning curve (curve.json)
  plots/fitness.png    best and mean fitness per generation (paper Fig. 7),
                       redrawn at most every REDRAW_EVERY_S while the run
                       goes on and always after its last generation; the
                       other figures and report.html come from `spacemod report`
  tensorboard/         the same curves and per-generation child statistics as
                       TensorBoard events (``tensorboard --logdir RUN``)

A generation's randomness is ``fold_in(PRNGKey(seed), generation)``, so a
resumed run replays exactly what an uninterrupted one would have done. The
records file is rewritten (atomically) before the checkpoint of the same
generation; on resume, records newer than the newest readable checkpoint are
dropped and redone, so nothing is lost or duplicated. A checkpoint newer than
the records cannot come from a kill, only from a copy made while the run was
writing (one file copied before a generation's commit, the other after it);
resume then takes the checkpoint before it, and the copy loses that
generation, which is redone, rather than its records.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import shutil
import time
import zipfile
from pathlib import Path
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import __version__, ahead, canonical, fitness, morphology, outer_loop, tensorboard_log
from spacemod_mjx import genome as G
from spacemod_mjx import genome_json
from spacemod_mjx.config import EvolveConfig, GenomeConfig, MorphologyConfig, from_dict, preset  # noqa: F401 (re-exported)
from spacemod_mjx.io import atomic_write, atomic_write_text, claim_unused_dir, save_figure

# /7: a record's success_rate and fuel_used are of the same last 100 episodes as its F, no longer of
# its last update's; /6: timings.jsonl holds the wall times, no longer the records
RUN_FORMAT = "spacemod-run/7"
READABLE_FORMATS = (RUN_FORMAT, "spacemod-run/6", "spacemod-run/5")
"""Run formats whose results this version reads (spacemod report): /5 records only have one key more."""

REDRAW_EVERY_S = 60.0
"""Seconds between two rebuilds of the derived outputs, plots/fitness.png
and tensorboard/, while a run goes on (both are rebuilt from all the
records). Together they cost 0.1-0.5 s of host time, more as the records
grow, and a sweep pays that once per run every generation: for the 12 runs
of the paper's sweep with residual policies, seconds of a 13 s generation.
The records, the checkpoint and best/ are still written every generation,
and the last generation always rebuilds both."""


class RunError(ValueError):
    """A run directory that cannot be used as asked. One line."""


class TimeLimitReached(Exception):
    """Raised before a generation that would end after the time limit
    (:func:`time_limited`); every generation before it is whole on disk."""

    def __init__(self, generation_seconds: float):
        super().__init__(f"a generation takes about {generation_seconds:.0f} s")
        self.generation_seconds = generation_seconds


def time_limited(evaluator: "Evaluator", seconds: float, start: float) -> "Evaluator":
    """``evaluator``, refusing (TimeLimitReached) a generation that, taking as
    long as the last one did from call to call, would end more than
    ``seconds`` after ``start`` (a time.monotonic() value). The first
    generation it is called for always runs: nothing yet says how long one
    takes. A run stopped so resumes as a killed one does, without losing the
    generation a kill would have cut."""
    last = None

    def check() -> None:
        nonlocal last
        now = time.monotonic()
        if last is not None and (now - start) + (now - last) > seconds:
            raise TimeLimitReached(now - last)
        last = now

    def limited(seed: int, genomes: Sequence[G.Genome]) -> "Evaluation":
        check()
        return evaluator(seed, genomes)

    def many(requests, envs=None):
        check()     # once for all the requests of a generation (sweep.lockstep)
        return evaluate_many(evaluator, requests, envs)

    limited.many = many
    return limited


def new_dir(out: Path) -> None:
    """Create the folder of a new run, sweep or group, or RunError where it
    holds anything but what a kill left while it was being made."""
    if not claim_unused_dir(out):
        raise RunError(f"{out}: already exists and is not empty; pass --resume to continue it")


def config_from_dict(d: dict) -> EvolveConfig:
    """Inverse of dataclasses.asdict for EvolveConfig (tuples restored)."""
    return from_dict(EvolveConfig, d, strict=False)


def _saved_config(run: Path, formats: tuple[str, ...] = (RUN_FORMAT,)) -> dict:
    """RUN/config.json, checked to be of one of ``formats``, or RunError."""
    path = Path(run) / "config.json"
    if not path.exists():
        raise RunError(f"{run}: not a run directory (no config.json)")
    try:
        saved = json.loads(path.read_text())
    except json.JSONDecodeError:
        raise RunError(f"{path}: corrupted (not JSON)") from None
    if not isinstance(saved, dict) or saved.get("format") not in formats:
        found = saved.get("format") if isinstance(saved, dict) else None
        raise RunError(f"{run}: made by another version of spacemod (format {found!r}, expected {RUN_FORMAT!r})")
    return saved


def load_config(run: Path, formats: tuple[str, ...] = (RUN_FORMAT,)) -> EvolveConfig:
    """The configuration a run directory was made with, or RunError. Resuming
    needs this version's format; reading the results, ``formats`` may add older ones."""
    path = Path(run) / "config.json"
    saved = _saved_config(run, formats)
    try:
        return config_from_dict(saved["config"])
    except (KeyError, TypeError, ValueError) as e:
        raise RunError(f"{path}: unusable config ({e})") from None


def ppo_evaluator(cfg: EvolveConfig, log: Callable[[str], None] = print):
    """The real inner loop: population PPO over the genomes, one compiled program.

    The returned evaluator also has ``.many(requests, envs=None)``, which
    trains the genomes of several requests [(seed, genomes), ...] in one
    program (sweep.py); each request's members get the keys they would get
    alone. ``envs`` gives each request its environment (FEEnv and MEEnv
    bodies then share the program); the rest of ``cfg`` is every request's.
    """
    from spacemod_mjx import ppo

    configs = {"ppo": cfg.ppo, "task": cfg.task, "physics": cfg.physics, "morphology": cfg.morphology,
               "genome": cfg.genome}

    def many(requests: Sequence[tuple[int, Sequence[G.Genome]]], envs: Sequence[str] | None = None) -> list[Evaluation]:
        envs = [cfg.env] * len(requests) if envs is None else list(envs)
        genomes = [g for _, gs in requests for g in gs]
        names = [e for e, (_, gs) in zip(envs, requests) for _ in gs]
        keys = jnp.concatenate([ppo.member_keys(seed, len(gs)) for seed, gs in requests])
        r = ppo.train(keys, genomes, names, cfg.ppo, cfg.task, cfg.physics, cfg.morphology, log=log, shard=True)
        host = functools.cache(lambda: jax.device_get(r.members))   # once, for every request's save
        out, start = [], 0
        for _, gs in requests:
            part = slice(start, start + len(gs))
            out.append(Evaluation(F=np.asarray(r.F[part], np.float64), success_rate=r.success_rate[part],
                                  fuel_used=r.fuel_used[part], train_seconds=np.full(len(gs), r.wall / len(genomes)),
                                  setup_seconds=np.full(len(gs), r.setup / len(genomes)),
                                  save=functools.partial(save, r, host, genomes, names, start),
                                  failed=np.asarray(r.failed[part], bool)))
            start += len(gs)
        return out

    def save(r, host, genomes, names, start: int, folder: Path, ids: Sequence[int]) -> None:
        from spacemod_mjx import policy_io

        policy_io.save_trained([folder / str(ident) for ident in ids], range(start, start + len(ids)), r, host(),
                               genomes, names, configs)

    def evaluate(seed: int, genomes: Sequence[G.Genome]) -> "Evaluation":
        return many([(seed, genomes)])[0]

    evaluate.many = many
    return evaluate


def evaluate_many(evaluator: "Evaluator", requests: Sequence[tuple[int, Sequence[G.Genome]]],
                  envs: Sequence[str] | None = None) -> list["Evaluation"]:
    """Evaluate several requests [(seed, genomes)], in one call where the evaluator can.

    ``envs``: each request's environment (None: the evaluator's own); only an
    evaluator with ``.many`` trains requests of several environments."""
    many = getattr(evaluator, "many", None)
    if many is None:
        if envs is not None and len(set(envs)) > 1:
            raise ValueError("this evaluator trains one environment; requests of several need .many")
        return [evaluator(seed, gs) for seed, gs in requests]
    return many(requests) if envs is None else many(requests, envs)


@dataclasses.dataclass
class Evaluation:
    """Per-individual results of the inner loop (host arrays [N])."""

    F: np.ndarray
    success_rate: np.ndarray
    fuel_used: np.ndarray
    train_seconds: np.ndarray
    save: Callable[[Path, Sequence[int]], None] | None = None
    """save(folder, ids): write each individual's trained policy to folder/<id>/."""
    failed: np.ndarray | None = None
    """bool [N]: training went NaN (else a NaN F means no episode ended)."""
    setup_seconds: np.ndarray | None = None
    """[N]: each individual's share of compiling the models on the host, like train_seconds."""
    save_seconds: float = 0.0
    """Writing the trained policies (set by the run that saved them)."""


Evaluator = Callable[[int, Sequence[G.Genome]], Evaluation]
"""(seed, genomes) -> Evaluation. The seed is distinct per generation."""


# ----------------------------------------------------------------------------
# State on the host
# ----------------------------------------------------------------------------

@dataclasses.dataclass
class State:
    generation: int                 # last completed generation
    next_id: int
    ids: np.ndarray                 # int [P]
    population: G.Genome            # numpy leaves [P, M]
    scores: outer_loop.Scores       # numpy leaves
    records: list
    timings: list = dataclasses.field(default_factory=list)   # one row per generation


def _stack(genomes: Sequence[G.Genome]) -> G.Genome:
    return jax.tree_util.tree_map(lambda *x: np.stack([np.asarray(v) for v in x]), *genomes)


def _unstack(pop: G.Genome) -> list[G.Genome]:
    n = np.asarray(pop.types).shape[0]
    return [jax.tree_util.tree_map(lambda x: np.asarray(x)[i], pop) for i in range(n)]


@functools.lru_cache(maxsize=None)
def _metrics_fn(morph: MorphologyConfig):
    return jax.jit(jax.vmap(lambda g: morphology.metrics(g, morph)))


def _score(genomes: Sequence[G.Genome], ev: Evaluation, cfg: EvolveConfig):
    """MA and the NSGA-II objectives for evaluated genomes (host arrays)."""
    m = _metrics_fn(cfg.morphology)(_stack(genomes))
    F = jnp.asarray(ev.F, jnp.float32)
    ma = fitness.assessment(m.f_s, m.f_c, m.f_m, F, cfg.fitness)
    obj = fitness.objectives(m.f_s, m.f_c, m.f_m, F)
    return outer_loop.Scores(np.asarray(ma), np.asarray(obj)), m


_NUMBERS = ("F", "success_rate", "fuel_used")


def _evaluate(genomes, ids, seed: int, cfg: EvolveConfig, cache: dict, policies: Path | None):
    """Run the inner loop (reusing cached designs when ``dedupe`` is on) and
    save the trained policies under ``policies/<id>/`` (unless None).

    A generator: it yields its one request (seed, genomes to train) and is sent
    the Evaluation; returns the Evaluation of all ``genomes``.
    """
    def save(ev, ids):
        start = time.perf_counter()
        if ev.save is not None and policies is not None:
            ev.save(policies, [int(i) for i in ids])
        return time.perf_counter() - start

    if not cfg.dedupe:
        ev = yield seed, genomes
        ev.save_seconds = save(ev, ids)
        return ev
    keys = [canonical.canonical_hash(g) for g in genomes]
    todo = [i for i, k in enumerate(keys) if k not in cache]
    seconds, setup, saving = np.zeros(len(keys)), np.zeros(len(keys)), 0.0
    if todo:
        fresh = yield seed, [genomes[i] for i in todo]
        saving = save(fresh, [ids[i] for i in todo])
        for j, i in enumerate(todo):
            cache[keys[i]] = tuple(float(getattr(fresh, name)[j]) for name in _NUMBERS)
        seconds[todo] = fresh.train_seconds
        if fresh.setup_seconds is not None:
            setup[todo] = fresh.setup_seconds
    rows = np.array([cache[k] for k in keys], dtype=np.float64).reshape(len(keys), -1)
    return Evaluation(*(rows[:, c] for c in range(rows.shape[1])), train_seconds=seconds,
                      setup_seconds=setup, save_seconds=saving)


def _cache_from(records: list[dict]) -> dict:
    """The de-duplication cache as it stood after these records (for resume)."""
    cache = {}
    nan = lambda x: np.nan if x is None else x
    for r in records:
        key = canonical.canonical_hash(genome_json.from_json(r["genome"]))
        cache.setdefault(key, (nan(r["F"]), nan(r["success_rate"]), nan(r["fuel_used"])))
    return cache


def standin_evaluator(seed: int, genomes: Sequence[G.Genome]) -> Evaluation:
    """A cheap inner loop for checking the outer loop without training: F rewards
    thrusters (up to six) and thrust along distinct signed axes, plus a little
    seed-dependent noise, as a trained F would have."""
    m = _metrics_fn(MorphologyConfig())(_stack(genomes))
    axes = np.asarray(jnp.sum((m.q_plus > 0).astype(jnp.float32) + (m.q_minus > 0).astype(jnp.float32), -1))
    thrusters = np.minimum(np.asarray(m.counts[:, G.PROPULSION]), 6)
    noise = np.random.default_rng(seed).normal(0.0, 2.0, len(genomes))
    F = 15.0 * thrusters + 20.0 * axes - 100.0 + noise
    return Evaluation(F=F, success_rate=np.clip(axes / 6.0, 0, 1), fuel_used=0.1 * thrusters,
                      train_seconds=np.zeros(len(genomes)))


def _records(generation, ids, parents, genomes, scores, metrics, ev: Evaluation) -> list[dict]:
    out = []
    for i, g in enumerate(genomes):
        f = float(scores.fitness[i])
        out.append({
            "generation": generation, "id": int(ids[i]),
            "parents": [int(p) for p in parents[i] if p >= 0],
            "genome": genome_json.to_json(g),
            "fitness": f if np.isfinite(f) else None,
            "f_s": float(metrics.f_s[i]), "f_c": float(metrics.f_c[i]), "f_m": float(metrics.f_m[i]),
            "F": float(ev.F[i]) if np.isfinite(ev.F[i]) else None,
            "success_rate": float(ev.success_rate[i]) if np.isfinite(ev.success_rate[i]) else None,
            "fuel_used": float(ev.fuel_used[i]) if np.isfinite(ev.fuel_used[i]) else None,
        })
    return out


# ----------------------------------------------------------------------------
# The run directory
# ----------------------------------------------------------------------------

def resolved_config(cfg: EvolveConfig) -> dict:
    return {"format": RUN_FORMAT, "spacemod_mjx": __version__, "jax": jax.__version__,
            "config": dataclasses.asdict(cfg)}


def _write_records(run: Path, records: list[dict]) -> None:
    text = "".join(json.dumps(r, sort_keys=True) + "\n" for r in records)
    atomic_write_text(run / "generations.jsonl", text)


def _write_checkpoint(run: Path, state: State, cfg: EvolveConfig) -> None:
    arrays = {f"pop_{k}": np.asarray(getattr(state.population, k)) for k in ("types", "parent", "face", "live")}
    arrays.update(ids=state.ids, fitness=state.scores.fitness, objectives=state.scores.objectives,
                  generation=np.int64(state.generation), next_id=np.int64(state.next_id),
                  config=np.frombuffer(json.dumps(resolved_config(cfg), sort_keys=True).encode(), np.uint8))
    path = run / "checkpoints" / f"gen_{state.generation:04d}.npz"
    atomic_write(path, lambda tmp: np.savez(open(tmp, "wb"), **arrays))


def _timing(generation: int, ev: Evaluation, cfg: EvolveConfig, wall: float) -> dict:
    """Where a generation's time went: kept apart from the records, which must
    not depend on how fast the machine was. Individuals reused by
    de-duplication took no time and trained no steps.

    train_seconds: initialising and training the individuals; setup_seconds:
    compiling their models on the host before that; save_seconds: writing
    their policies; wall_seconds: the generation from breeding to its last
    score, all of these included but not the writing of its results that
    follows. In a sweep the inner loop is shared: train and setup are this
    run's share of it, while wall_seconds also holds the other runs' share
    and their breeding and writing."""
    seconds = float(np.sum(ev.train_seconds))
    trained = int(np.count_nonzero(ev.train_seconds))
    steps = trained * cfg.ppo.num_updates * cfg.ppo.steps_per_update
    setup = None if ev.setup_seconds is None else float(np.sum(ev.setup_seconds))
    return {"generation": generation, "individuals": len(ev.F), "train_seconds": seconds,
            "setup_seconds": setup, "save_seconds": float(ev.save_seconds), "wall_seconds": wall,
            "env_steps_per_s": steps / seconds if seconds > 0 else None,
            "device": jax.devices()[0].device_kind}


def read_timings(run: Path) -> list[dict]:
    """RUN/timings.jsonl ([] if absent or unreadable: it is informative only)."""
    path = Path(run) / "timings.jsonl"
    try:
        return [json.loads(line) for line in path.read_text().splitlines()]
    except (OSError, json.JSONDecodeError):
        return []


def _read_checkpoint(path: Path, records: list[dict]) -> State:
    with np.load(path) as z:
        pop = G.Genome(*(z[f"pop_{k}"] for k in ("types", "parent", "face", "live")))
        generation = int(z["generation"])
        state = State(generation=generation, next_id=int(z["next_id"]), ids=z["ids"].copy(), population=pop,
                      scores=outer_loop.Scores(z["fitness"].copy(), z["objectives"].copy()),
                      records=[r for r in records if r["generation"] <= generation])
    return state


def read_records(run: Path) -> list[dict]:
    """RUN/generations.jsonl ([] if absent), or RunError naming a corrupted line."""
    records = []
    path = Path(run) / "generations.jsonl"
    if path.exists():
        for n, line in enumerate(path.read_text().splitlines(), start=1):
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                raise RunError(f"{path}:{n}: corrupted record (not JSON)") from None
    return records


def _load_latest(run: Path, warn: Callable[[str], None]) -> State | None:
    records = read_records(run)
    recorded = max((r["generation"] for r in records), default=-1)
    for ckpt in sorted((run / "checkpoints").glob("gen_*.npz"), reverse=True):
        try:
            state = _read_checkpoint(ckpt, records)
        except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as e:
            warn(f"warning: checkpoint {ckpt.name} is unreadable ({type(e).__name__}); using the previous one")
            continue
        if state.generation > recorded:
            warn(f"warning: checkpoint {ckpt.name} is newer than generations.jsonl (a copy made while the run "
                 f"was writing?); using the previous one")
            continue
        state.timings = [t for t in read_timings(run) if t.get("generation", 1 << 30) <= state.generation]
        return state
    return None


def _check_resumable(run: Path, cfg: EvolveConfig) -> bool:
    """RunError unless ``run`` was made with ``cfg``, up to the number of
    generations, which says only where to stop: nothing a generation does
    depends on it, so a run may be extended on resume. True if that number
    differs from the saved one."""
    saved = _saved_config(run)
    want = json.loads(json.dumps(dataclasses.asdict(cfg)))
    have = saved.get("config", {})
    try:
        full = json.loads(json.dumps(dataclasses.asdict(config_from_dict(have))))
    except (TypeError, ValueError):
        full = {}
    have = _with_defaults(have, full)
    diff = _first_difference({**have, "generations": None}, {**want, "generations": None})
    if diff:
        raise RunError(f"{run}: was made with a different config ({diff}); resume with the same flags")
    return have.get("generations") != cfg.generations


def _with_defaults(saved, full):
    """``saved`` with the options it lacks taken from ``full`` (the same config
    with this version's defaults filled in). An option added since a run was
    made defaults to what runs did before it, so the run still resumes; an
    option the run has and this version lacks stays, and differs."""
    if not (isinstance(saved, dict) and isinstance(full, dict)):
        return saved
    return {**{k: v for k, v in full.items() if k not in saved},
            **{k: _with_defaults(v, full.get(k)) for k, v in saved.items()}}


def _first_difference(a, b, path="") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            d = _first_difference(a.get(k), b.get(k), f"{path}.{k}" if path else k)
            if d:
                return d
        return None
    return None if a == b else f"{path}: {a!r} there, {b!r} now"


def _write_best(run: Path, state: State, cfg: EvolveConfig) -> None:
    from spacemod_mjx import mjcf

    best = best_index(state.scores.fitness)
    g = _unstack(state.population)[best]
    (run / "best").mkdir(exist_ok=True)
    genome_json.save(run / "best" / "genome.json", g, name=f"id-{int(state.ids[best])}")
    atomic_write_text(run / "best" / "robot.xml", mjcf.standalone_xml(g, cfg.morphology, cfg.physics,
                                                                       name=f"best-id-{int(state.ids[best])}"))
    source = run / "policies" / str(int(state.ids[best]))
    if source.is_dir():
        _replace_dir(source, run / "best" / "policy")


def _replace_dir(source: Path, dest: Path) -> None:
    """Copy a folder over ``dest`` so that ``dest`` is always whole (copy, then rename)."""
    import tempfile

    from spacemod_mjx.io import move_into_place

    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))
    shutil.copytree(source, tmp / "x")
    move_into_place(tmp / "x", dest)
    shutil.rmtree(tmp, ignore_errors=True)


def plot_fitness(run: Path, population_history: list[tuple[int, np.ndarray]]) -> None:
    """Best and mean fitness of the population per generation (paper Fig. 7)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gens = [g for g, _ in population_history]
    best, mean = zip(*(best_and_mean(f) for _, f in population_history))
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=120)
    ax.plot(gens, best, label="best", color="tab:red")
    ax.plot(gens, mean, label="mean", color="tab:blue")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness (MA)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    (run / "plots").mkdir(exist_ok=True)
    save_figure(fig, run / "plots" / "fitness.png")


def best_index(f: np.ndarray) -> int:
    """Index of the fittest in ``f`` [N], failed (non-finite) ones ranked last."""
    return int(np.argmax(np.where(np.isfinite(f), f, -np.inf)))


def best_never_caught(state: State, cfg: EvolveConfig) -> str | None:
    """A warning for the user when the run's best body caught the evader in
    none of its last training episodes, those its F averages (its success
    rate 0 or undefined), saying why it ranks first where the reason is the
    free ending of a spent episode; None when it did catch."""
    ident = int(state.ids[best_index(state.scores.fitness)])
    rec = next((r for r in reversed(state.records) if r["id"] == ident), None)
    if rec is None or (rec["success_rate"] or 0.0) > 0.0:
        return None
    from spacemod_mjx.ppo import RING

    line = f"the best body (id {ident}) caught the evader in none of its last {RING} training episodes"
    empty = all(m["type"] != "energy" for m in rec["genome"]["modules"])
    if empty and cfg.task.end_when_spent and not cfg.task.spent_end_needs_fuel:
        return (f"warning: {line}; it has no energy module, so its tank is empty from the start and its "
                "episodes end, without a penalty, once the range opens (docs/task.md, 'fuel out'; "
                "--task.spent-end-needs-fuel makes such a body drift to the time limit instead)")
    # A short run (the smoke preset) is not expected to catch: a note, not a warning.
    return f"note: {line}"


def best_and_mean(f: np.ndarray) -> tuple[float, float]:
    """Best and mean of the finite fitnesses in ``f`` [N] (NaN, NaN if none)."""
    f = f[np.isfinite(f)]
    return (float(f.max()), float(f.mean())) if f.size else (np.nan, np.nan)


def population_pools(records: list[dict], cfg: EvolveConfig) -> list[tuple[int, list[dict]]]:
    """Replay replacement from the records: the population's records after each generation."""
    by_gen: dict[int, list[dict]] = {}
    for r in records:
        by_gen.setdefault(r["generation"], []).append(r)
    pools, pool = [], []
    for g in sorted(by_gen):
        pool = pool + by_gen[g]
        if g > 0 and cfg.algo != "nsga2":
            pool = [pool[i] for i in np.argsort(-record_fitness(pool), kind="stable")[:cfg.population]]
        pools.append((g, pool))
    return pools


def record_fitness(records: list[dict]) -> np.ndarray:
    """Fitness of records [N], -inf where it is missing (failed individuals)."""
    return np.array([r["fitness"] if r["fitness"] is not None else -np.inf for r in records], np.float64)


def population_history(pools: list[tuple[int, list[dict]]]) -> list[tuple[int, np.ndarray]]:
    """The population's fitnesses after each generation, from :func:`population_pools`."""
    return [(g, record_fitness(pool)) for g, pool in pools]


# ----------------------------------------------------------------------------
# The loop
# ----------------------------------------------------------------------------

def _propose_fn(cfg: EvolveConfig):
    # Keyed by what breeding reads, not the whole config, so that the runs of
    # a sweep that differ only in seed or environment share one compilation.
    return _propose_jit(cfg.algo, cfg.children, cfg.n_init, cfg.genome, cfg.operators, cfg.group)


@functools.lru_cache(maxsize=None)
def _propose_jit(algo: str, children: int, n_init: int, genome: GenomeConfig, operators, group: int):
    return jax.jit(lambda key, pop, scores: outer_loop.propose(
        key, algo, pop, scores, children, n_init, genome, operators, group))


def _replace_fn(cfg: EvolveConfig):
    return _replace_jit(cfg.algo)


@functools.lru_cache(maxsize=None)
def _replace_jit(algo: str):
    return jax.jit(lambda pop, scores, kids, kid_scores: outer_loop.replace(algo, pop, scores, kids, kid_scores))


@functools.lru_cache(maxsize=None)
def _initial_fn(size: int, n_init: int, genome: GenomeConfig):
    return jax.jit(lambda k: outer_loop.initial_population(k, size, n_init, genome))


def generation_key(seed: int, generation: int):
    return jax.random.fold_in(jax.random.PRNGKey(seed), generation)


def run(cfg: EvolveConfig, out, evaluator: Evaluator, resume: bool = False,
        log: Callable[[str], None] = print, write: bool = True) -> State:
    """Run (or resume) an evolution into directory ``out``; returns the final state.

    ``write``: False for every process of a cluster but the first
    (cluster.py): it runs the same generations and reads ``out`` to resume,
    but writes nothing.
    """
    steps = generations(cfg, out, resume, log, write)
    try:
        request = next(steps)
        while True:
            request = steps.send(evaluator(*request))
    except StopIteration as stop:
        return stop.value


def generations(cfg: EvolveConfig, out, resume: bool = False, log: Callable[[str], None] = print,
                write: bool = True):
    """:func:`run` as a generator: it yields each inner-loop request (seed,
    genomes), is sent its Evaluation, and returns the final State. Several of
    them advance in lockstep with their requests merged (sweep.py)."""
    out = Path(out)
    if resume:
        extended = _check_resumable(out, cfg)
        if write:
            for stale in out.rglob(".*.tmp"):   # left by a kill during an atomic write
                stale.unlink()
            for stale in [*out.glob("best/.*"), *out.glob("policies/.*"), *out.glob(".tensorboard.*")]:
                shutil.rmtree(stale, ignore_errors=True)
        state = _load_latest(out, log)
        if state is not None and state.generation > cfg.generations:
            raise RunError(f"{out}: has run {state.generation} generations already; "
                           f"--generations {cfg.generations} would end it before where it is")
        if extended and write:
            atomic_write_text(out / "config.json", json.dumps(resolved_config(cfg), indent=1, sort_keys=True))
            log(f"{out}: now runs to generation {cfg.generations}")
    elif write:
        new_dir(out)
        atomic_write_text(out / "config.json", json.dumps(resolved_config(cfg), indent=1, sort_keys=True))
        state = None
    else:
        state = None
    if write:
        (out / "checkpoints").mkdir(exist_ok=True)
    policies = out / "policies" if write else None
    rebuilt = -float("inf")

    def commit(out, state, cfg, log, started, first):
        nonlocal rebuilt
        if not write:
            return
        now = time.perf_counter()
        derived = state.generation >= cfg.generations or now - rebuilt >= REDRAW_EVERY_S
        rebuilt = now if derived else rebuilt
        _commit(out, state, cfg, log, started, first, derived)
    cache = _cache_from(state.records) if (state is not None and cfg.dedupe) else {}
    started = time.perf_counter()
    first = 0 if state is None else state.generation + 1   # the first generation this call runs (for the ETA)

    mark = time.perf_counter()      # where the generation under way began
    propose, replace = _propose_fn(cfg), _replace_fn(cfg)
    if state is None:
        key = generation_key(cfg.seed, 0)
        pop, ok = _initial_fn(cfg.population, cfg.n_init, cfg.genome)(key)
        if not bool(np.all(np.asarray(ok))):
            raise RunError("could not draw a valid initial population")
        host = jax.tree_util.tree_map(np.asarray, pop)
        genomes = _unstack(host)
        if cfg.generations > 0 and _breeds_ahead():
            _breed_ahead(cfg, propose, replace, host)
        ids = np.arange(cfg.population)
        log(f"generation 0/{cfg.generations}: training individuals {ids[0]}-{ids[-1]} at once")
        ev = yield from _evaluate(genomes, ids, cfg.seed * 1_000_003, cfg, cache, policies)
        scores, metrics = _score(genomes, ev, cfg)
        _log_individuals(log, 0, ids, scores, ev)
        records = _records(0, ids, np.full((cfg.population, 2), -1), genomes, scores, metrics, ev)
        state = State(0, cfg.population, ids, _stack(genomes), scores, records,
                      [_timing(0, ev, cfg, time.perf_counter() - mark)])
        commit(out, state, cfg, log, started, first)
        mark = time.perf_counter()

    while state.generation < cfg.generations:
        g = state.generation + 1
        key = generation_key(cfg.seed, g)
        pop = jax.tree_util.tree_map(jnp.asarray, state.population)
        scores = jax.tree_util.tree_map(jnp.asarray, state.scores)
        kids, parents, ok, _ = ahead.call(propose, key, pop, scores)
        if not bool(np.all(np.asarray(ok))):
            raise RunError(f"generation {g}: breeding found no valid child within "
                           f"{cfg.operators.max_attempts} attempts")
        kid_genomes = _unstack(jax.tree_util.tree_map(np.asarray, kids))
        kid_ids = state.next_id + np.arange(cfg.children)
        log(f"generation {g}/{cfg.generations}: training individuals {kid_ids[0]}-{kid_ids[-1]} at once")
        ev = yield from _evaluate(kid_genomes, kid_ids, cfg.seed * 1_000_003 + g, cfg, cache, policies)
        kid_scores, metrics = _score(kid_genomes, ev, cfg)
        _log_individuals(log, g, kid_ids, kid_scores, ev)
        parent_ids = np.where(np.asarray(parents) >= 0, state.ids[np.clip(np.asarray(parents), 0, None)], -1)
        new_pop, new_scores, kept = ahead.call(replace, pop, scores, kids,
                                               jax.tree_util.tree_map(jnp.asarray, kid_scores))
        pool_ids = np.concatenate([state.ids, kid_ids])
        state = State(
            generation=g, next_id=state.next_id + cfg.children, ids=pool_ids[np.asarray(kept)],
            population=jax.tree_util.tree_map(np.asarray, new_pop),
            scores=jax.tree_util.tree_map(np.asarray, new_scores),
            records=state.records + _records(g, kid_ids, parent_ids, kid_genomes, kid_scores, metrics, ev),
            timings=state.timings + [_timing(g, ev, cfg, time.perf_counter() - mark)])
        commit(out, state, cfg, log, started, first)
        mark = time.perf_counter()
    return state


def _breeds_ahead() -> bool:
    """Whether generation 0 compiles the breeding programs on another thread
    while it trains. Not on the CPU: its cores are the ones that compile and
    run the trainer then, and the smoke preset took 51-52 s with it against
    46-48 s without (the 2-core CPU, compile cache off). An accelerator's
    host has cores to spare while the device trains."""
    return jax.default_backend() != "cpu" and not ahead.turned_off()


def _breed_ahead(cfg: EvolveConfig, propose, replace, population) -> None:
    """Compile the breeding programs on another thread while generation 0
    trains (:mod:`ahead`); the generation loop then finds them compiled.

    Their arguments are made the way the loop makes them (host arrays put
    on the device, uncommitted; the children committed by propose), so the
    programs are those the loop's calls ask for.
    """
    def scores(n):
        return outer_loop.Scores(jnp.zeros((n,), jnp.float32), jnp.zeros((n, 4), jnp.float32))
    key = generation_key(cfg.seed, 1)
    pop, pop_scores = jax.tree_util.tree_map(jnp.asarray, population), scores(cfg.population)
    # Traced here first, so that the compiling thread reuses the trace.
    kids = jax.eval_shape(propose, key, pop, pop_scores)[0]
    ahead.start(propose, key, pop, pop_scores)
    ahead.start(replace, pop, pop_scores, ahead.placed(kids), scores(cfg.children))


def _log_individuals(log, generation: int, ids, scores, ev: Evaluation) -> None:
    fmt = lambda x: "nan" if not np.isfinite(x) else f"{x:.2f}"
    for i, ident in enumerate(ids):
        failed = ev.failed is not None and bool(ev.failed[i])
        fit = ("-inf (failed: training went NaN)" if failed else
               "-inf (no episode ended in training)" if np.isnan(ev.F[i]) else fmt(scores.fitness[i]))
        log(f"  generation {generation} individual {int(ident)}: fitness {fit}  "
            f"F {fmt(ev.F[i])}  success {fmt(ev.success_rate[i])}  fuel {fmt(ev.fuel_used[i])} kg")


def _commit(out: Path, state: State, cfg: EvolveConfig, log, started: float, first: int,
            derived: bool = True) -> None:
    """Records first, then the checkpoint: see the module docstring. ``first``:
    the first generation run since ``started`` (a resumed run starts late);
    ``derived``: whether to rebuild plots/fitness.png and tensorboard/."""
    _write_records(out, state.records)
    atomic_write_text(out / "timings.jsonl", "".join(json.dumps(t, sort_keys=True) + "\n" for t in state.timings))
    _write_checkpoint(out, state, cfg)
    _write_best(out, state, cfg)
    if derived:
        history = population_history(population_pools(state.records, cfg))
        plot_fitness(out, history)
        tensorboard_log.write(out, state.records, history, state.timings)
    f = state.scores.fitness[np.isfinite(state.scores.fitness)]
    elapsed = time.perf_counter() - started
    done = state.generation + 1 - first
    eta = elapsed / done * (cfg.generations - state.generation) if done > 0 else 0.0
    log(f"generation {state.generation}/{cfg.generations}  evaluated {len(state.records)}  "
        f"best {f.max() if f.size else float('nan'):.1f}  mean {f.mean() if f.size else float('nan'):.1f}  "
        f"elapsed {elapsed:.0f} s  left ~{eta:.0f} s")
