"""Measured speed: random-action physics rollouts of P bodies x N envs, the
population trainer, one generation of the evolution, and brax's ppo.train
run body by body on the same device (the suite of ``spacemod bench``)."""

from __future__ import annotations

import collections
import dataclasses
import json
import re
import time

import jax
import jax.numpy as jnp
import numpy as np

from spacemod_mjx import config, evolve, loops, mjcf, operators, physics, rollout, scenario
from spacemod_mjx.config import GenomeConfig, MorphologyConfig, PhysicsConfig, PPOConfig, TaskConfig


def physics_config(settings: list[str]) -> PhysicsConfig:
    """The default PhysicsConfig with the scripts' ``--set FIELD=VALUE`` changes
    (repeatable), to see what one part of the step costs. VALUE is read as
    JSON (``5``, ``0.5``, ``true``, ``null``; ``none`` is taken for ``null``)
    and checked by the same conversion as the scripts' ``--physics '{...}'``."""
    changes = {}
    for item in settings:
        name, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item!r}: expected FIELD=VALUE")
        try:
            changes[name] = None if value.lower() == "none" else json.loads(value)
        except json.JSONDecodeError:
            changes[name] = value       # a word: the config's check names the field
    try:
        return config.from_dict(PhysicsConfig, changes)
    except (TypeError, ValueError) as e:
        raise SystemExit(f"--set: {e}") from None


def random_bodies(key, population: int, cfg: GenomeConfig = GenomeConfig(), lo: int = 4):
    """P random valid genomes with 4..max_modules modules (stacked pytree)."""
    k_n, k_g = jax.random.split(key)
    sizes = jax.random.randint(k_n, (population,), lo, cfg.max_modules + 1)
    pop, ok = operators.random_genomes(jax.random.split(k_g, population), sizes, cfg)
    operators.check_bred(ok, "random genomes")
    return pop


def random_genome_list(key, population: int, cfg: GenomeConfig = GenomeConfig()) -> list:
    """:func:`random_bodies` as a list of host genomes, the form ``ppo.train`` takes."""
    host = jax.device_get(random_bodies(key, population, cfg))
    return [jax.tree_util.tree_map(lambda x: x[i], host) for i in range(population)]


def build(population: int, seed: int = 0, phys: PhysicsConfig = PhysicsConfig(),
          morph: MorphologyConfig = MorphologyConfig()):
    """(genomes, batched mjx.Model, in_axes, Body[P])."""
    genomes = random_bodies(jax.random.PRNGKey(seed), population)
    model, in_axes = mjcf.batch_models(genomes, morph, phys)
    bodies = jax.vmap(lambda g: physics.body_from_genome(g, morph, phys))(genomes)
    return genomes, model, in_axes, bodies


def rollout_fn(in_axes, phys: PhysicsConfig, fleeing: bool, steps: int):
    """jit: (keys [P, N], model, bodies) -> (final rho [P, N, 3], all finite [P, N]).

    Nothing is recorded per step, so long stress runs (10^4 steps) fit in memory;
    finiteness is checked on the whole state after every control interval.
    """
    def one_env(key, model, body):
        k0, k1 = jax.random.split(key)
        state = scenario.initial_state(k0, model, phys)

        def one(carry, k):
            state, finite = carry
            state, _ = physics.control_step(body, phys, fleeing, state,
                                            rollout.random_policy(k, state))
            ok = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(state)]))
            return (state, finite & ok), None

        (final, finite), _ = jax.lax.scan(one, (state, jnp.bool_(True)), jax.random.split(k1, steps))
        return final.pursuer.rho, finite

    per_body = jax.vmap(one_env, in_axes=(0, None, None))
    return jax.jit(jax.vmap(per_body, in_axes=(0, in_axes, 0)))


def env_throughput(population: int, envs: int, steps: int, seed: int = 0, repeats: int = 2,
                   phys: PhysicsConfig = PhysicsConfig(), fleeing: bool = True) -> dict:
    """Random-action env steps per second at P x N, after compilation."""
    _, model, in_axes, bodies = build(population, seed, phys)
    fn = rollout_fn(in_axes, phys, fleeing, steps)
    keys = jax.random.split(jax.random.PRNGKey(seed + 1), population * envs).reshape(population, envs, -1)
    t0 = time.perf_counter()
    rho, finite = fn(keys, model, bodies)
    jax.block_until_ready(rho)
    compile_s = time.perf_counter() - t0
    times = []
    for r in range(repeats):
        keys = jax.random.split(jax.random.PRNGKey(seed + 2 + r), population * envs).reshape(population, envs, -1)
        t0 = time.perf_counter()
        rho, finite = fn(keys, model, bodies)
        jax.block_until_ready(rho)
        times.append(time.perf_counter() - t0)
    # repeats=0 (long stress runs) times the first call, compilation included.
    best = min(times) if times else compile_s
    return {
        "population": population, "envs": envs, "control_steps": steps,
        "env_steps_per_s": population * envs * steps / best,
        "physics_substeps_per_control_step": phys.burn_substeps + phys.coast_substeps,
        "seconds": best, "first_call_seconds": compile_s,
        "all_finite": bool(np.asarray(finite).all()),
        "device": str(jax.devices()[0].device_kind), "backend": jax.default_backend(),
        "physics": dataclasses.asdict(phys),
    }


def step_operations(model, in_axes, bodies, phys: PhysicsConfig = PhysicsConfig()) -> collections.Counter:
    """Operations by kind in the program of one control step of P bodies
    (batched model, Body[P]), traced with the inner loops unrolled as on a
    GPU, before XLA's own passes. Needs no GPU: it counts the program, and
    the count does not depend on P."""
    p = jax.tree_util.tree_leaves(bodies)[0].shape[0]
    start = jax.vmap(lambda k, m: scenario.initial_state(k, m, phys), in_axes=(0, in_axes))
    state = jax.jit(start)(jax.random.split(jax.random.PRNGKey(0), p), model)
    step = jax.vmap(lambda b, s, d: physics.control_step(b, phys, True, s, d))
    rolled = loops.unrolled
    loops.unrolled = lambda: True
    try:
        text = jax.jit(step).lower(bodies, state, jnp.zeros((p, 3))).as_text(dialect="hlo")
    finally:
        loops.unrolled = rolled
    return collections.Counter(re.findall(r"= \S+ ([a-z][\w-]*)\(", text))


# -- the suite of `spacemod bench` ----------------------------------------------

@dataclasses.dataclass(frozen=True)
class BenchScale:
    """What the suite runs at one scale."""

    env_shapes: tuple[tuple[int, int], ...]
    """(P bodies, N envs each) of the physics rollouts."""
    env_steps: int
    """Control steps per physics rollout."""
    train_population: int
    """P of the training measurement, and of brax's sequential equivalent."""
    train_ppo: PPOConfig
    """PPO settings of the training and brax measurements (steps per body included)."""
    generation_preset: str
    """The evolution preset (evolve.preset) whose generation is timed."""


SCALES = {
    # Fits a 2-core CPU in about two minutes, mostly compilation. Training at
    # the smoke preset's P and PPO settings lets its generation reuse the program.
    "quick": BenchScale(env_shapes=((1, 8), (16, 8), (64, 4)), env_steps=2, train_population=4,
                        train_ppo=evolve.preset("smoke").ppo, generation_preset="smoke"),
    # For an accelerator: the paper's settings, and 20 of its 391 updates for
    # the training and brax measurements.
    "full": BenchScale(env_shapes=((1, 2048), (16, 2048), (64, 2048)), env_steps=20, train_population=16,
                       train_ppo=PPOConfig(total_steps=40_960), generation_preset="paper"),
}


def train_throughput(bodies: list, env_name: str, cfg: PPOConfig, seed: int = 0, log=None) -> dict:
    """Population PPO over ``bodies`` (host genomes): wall time (compilation
    included) and the steady env steps/s of the chunks after the first."""
    from spacemod_mjx import ppo

    marks = []
    start = time.perf_counter()
    r = ppo.train(seed, bodies, env_name, cfg, TaskConfig(), PhysicsConfig(), MorphologyConfig(), log=log,
                  on_chunk=lambda done, _: marks.append((done, time.perf_counter())))
    steady = None
    if len(marks) >= 3:   # the first chunk pays the compilation
        (u0, t0), (u1, t1) = marks[1], marks[-1]
        steady = len(bodies) * (u1 - u0) * cfg.steps_per_update / (t1 - t0)
    return {"population": len(bodies), "steps_per_body": cfg.num_updates * cfg.steps_per_update,
            "seconds": time.perf_counter() - start, "steady_env_steps_per_s": steady,
            "first_chunk_seconds": marks[1][1] - marks[0][1] if len(marks) > 1 else None,
            "failed": int(np.asarray(r.failed).sum())}


def generation_seconds(preset: str, env_name: str, seed: int = 0, log=None) -> dict:
    """One generation of ``preset`` on ``env_name``: its G children trained and scored.

    A run compiles its trainer once (``ppo.cached_population``), so after
    :func:`train_throughput` at the same P and PPO settings this is what every
    generation costs; ``compiled`` says whether this call had to compile.
    """
    from spacemod_mjx import ppo

    cfg = evolve.preset(preset, seed=seed, env=env_name)
    kids = random_genome_list(jax.random.PRNGKey(seed + 7), cfg.children, cfg.genome)
    evaluate = evolve.ppo_evaluator(cfg, log=log or (lambda _: None))
    built = ppo.compiled_programs()
    t0 = time.perf_counter()
    ev = evaluate(seed, kids)
    wall = time.perf_counter() - t0
    return {"preset": preset, "children": cfg.children, "steps_per_body": cfg.ppo.num_updates * cfg.ppo.steps_per_update,
            "seconds": wall, "compiled": ppo.compiled_programs() != built, "generations": cfg.generations,
            "failed": int(np.sum(~np.isfinite(ev.F))),
            # generation 0 trains the P initial bodies, then G children per generation
            "run_estimate_seconds": wall * (cfg.generations + cfg.population / cfg.children)}


def brax_seconds_per_body(genome, env_name: str, cfg: PPOConfig, seed: int = 0) -> float:
    """brax's ppo.train on one body, wall time with its compilation (which a
    user running brax body after body pays for every body)."""
    from spacemod_mjx import baseline
    from spacemod_mjx.envs import pursuit

    env = pursuit.for_genome(env_name, genome, TaskConfig(), PhysicsConfig(), MorphologyConfig())
    return baseline.train(env, cfg, seed, run_evals=False)[1]


PARTS = ("physics", "training", "generation", "brax")
"""The measurements of :func:`suite`, in the order it runs them."""


def suite(scale: BenchScale, seed: int = 0, parts: tuple[str, ...] = PARTS, env_name: str = "meenv",
          log=lambda _: None) -> dict:
    """The measurements of ``spacemod bench`` named in ``parts`` at ``scale``, as
    one dict; the keys of a part left out are None (a full scale on a GPU can
    then be run in pieces that each fit a time limit)."""
    out = {"device": str(jax.devices()[0].device_kind), "backend": jax.default_backend(),
           "jax": jax.__version__, "env": env_name, "scale": dataclasses.asdict(scale), "parts": list(parts),
           "env_steps_per_s": None, "train_steps_per_s": None, "generation_seconds": None,
           "baseline_brax_seconds_per_morphology": None}
    if "physics" in parts:
        rows = []
        for p, n in scale.env_shapes:
            log(f"physics: {p} bodies x {n} envs, {scale.env_steps} control steps")
            r = env_throughput(p, n, scale.env_steps, seed, repeats=1, fleeing=env_name == "meenv")
            rows.append({k: r[k] for k in ("population", "envs", "control_steps", "env_steps_per_s", "seconds",
                                           "first_call_seconds", "all_finite")})
            log(f"  {r['env_steps_per_s']:,.0f} env steps/s, {1e3 * r['seconds'] / scale.env_steps:.1f} ms per step")
        out["physics"] = rows
        out["env_steps_per_s"] = {f"{r['population']}x{r['envs']}": r["env_steps_per_s"] for r in rows}

    bodies = random_genome_list(jax.random.PRNGKey(seed + 3), scale.train_population)
    t = None
    if "training" in parts:
        log(f"training: {scale.train_population} bodies x {scale.train_ppo.total_steps} steps")
        t = train_throughput(bodies, env_name, scale.train_ppo, seed)
        out["training"] = t
        out["train_steps_per_s"] = t["steady_env_steps_per_s"] or t["population"] * t["steps_per_body"] / t["seconds"]
        log(f"  {out['train_steps_per_s']:,.0f} env steps/s with learning, {t['seconds']:.1f} s in all")

    if "generation" in parts:
        log(f"one generation of the {scale.generation_preset!r} preset")
        g = generation_seconds(scale.generation_preset, env_name, seed)
        out["generation"] = g
        out["generation_seconds"] = g["seconds"]
        log(f"  {g['seconds']:.1f} s{' (compilation included)' if g['compiled'] else ''}; "
            f"the whole run about {g['run_estimate_seconds'] / 60:.1f} min")

    if "brax" in parts:
        log(f"brax ppo.train: 1 body x {scale.train_ppo.total_steps} steps")
        b = brax_seconds_per_body(bodies[0], env_name, scale.train_ppo, seed)
        out["baseline_brax_seconds_per_morphology"] = b
        if t is not None:
            out["speedup_vs_sequential_brax"] = b * t["population"] / t["seconds"]
            log(f"  {b:.1f} s per body; {t['population']} bodies one after another {b * t['population']:.0f} s, "
                f"{out['speedup_vs_sequential_brax']:.1f}x the population trainer's {t['seconds']:.1f} s")
        else:
            log(f"  {b:.1f} s per body")
    return out
