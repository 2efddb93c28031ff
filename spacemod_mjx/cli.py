"""The ``spacemod`` command.

Each sub-command is a frozen dataclass whose fields are the flags; tyro builds
the parser from those same dataclasses, including the nested configs, so a
flag exists exactly where the code reads it. User errors end in one line on
stderr and exit code 2.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import re
import sys
import time
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import tyro

from spacemod_mjx.config import (PRESETS, ClusterConfig, EvolveConfig, GenomeConfig, MorphologyConfig,
                                 PhysicsConfig, PPOConfig, TaskConfig)
from spacemod_mjx.config import preset as named_preset
from spacemod_mjx.io import unused_dir

FAILED = 1
USER_ERROR = 2
INTERRUPTED = 130
TIME_LIMIT = 75     # sysexits' EX_TEMPFAIL: stopped within --time-limit, to be resumed
MAX_SIMULATED_TIME = 32_768.0   # s; see orbit.phase


class UserError(Exception):
    """Bad input from the user; printed as one line, exit code 2."""


@dataclasses.dataclass(frozen=True)
class Validate:
    """Check a genome file against every rule and summarise its body."""

    file: Annotated[Path, tyro.conf.Positional]
    """Genome file, ``spacemod-genome/1`` or ``paper-FED`` JSON."""
    json: bool = False
    """Print the summary as one JSON object instead of text."""
    genome: GenomeConfig = GenomeConfig()
    morphology: MorphologyConfig = MorphologyConfig()

    def run(self) -> int:
        from spacemod_mjx import summary

        g = _load_genome(self.file, self.genome)
        info = summary.summarise(g, self.morphology)
        print(json.dumps(info) if self.json else summary.format_text(info, str(self.file)))
        return 0


def _load_genome(path: Path, cfg: GenomeConfig):
    from spacemod_mjx.genome_json import GenomeError, load

    try:
        return load(path, cfg)
    except GenomeError as e:
        raise UserError(str(e)) from None


def _cannot_write(folder: Path) -> str | None:
    """Why no file can be created in ``folder``, or None. Tried, not guessed
    from permission bits, which say nothing of read-only mounts or of root."""
    import tempfile

    try:
        with tempfile.TemporaryFile(dir=folder):
            return None
    except OSError as e:
        return e.strerror or type(e).__name__


def _check_output(path: Path) -> None:
    """Fail before any work if the output file cannot be written."""
    parent = path.resolve().parent
    if not parent.is_dir():
        raise UserError(f"{path}: folder {parent} does not exist")
    if path.is_dir():
        raise UserError(f"{path}: is a directory")
    why = _cannot_write(parent)
    if why:
        raise UserError(f"{path}: folder {parent} is not writable ({why})")


def _make_output_dir(path: Path) -> None:
    """Create the output folder now, so that a bad --out fails before any work."""
    if path.exists() and not path.is_dir():
        raise UserError(f"{path}: exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"{path}: cannot create it ({e.strerror or type(e).__name__})") from None
    why = _cannot_write(path)
    if why:
        raise UserError(f"{path}: cannot write there ({why})")


def _new_run_dir(out: Path) -> None:
    """Create the folder of a new run (or sweep), which must not hold one already."""
    if not unused_dir(out):
        raise UserError(f"{out}: already exists and is not empty; pass --resume {out} to continue it")
    _make_output_dir(out)


def _trained_policy(path: Path, g, what) -> tuple[dict, object]:
    """(configs, act) of the checkpoint at ``path``, which must have been
    trained for genome ``g`` (``what`` names it in the error)."""
    from spacemod_mjx.genome_json import to_json
    from spacemod_mjx.policy_io import PolicyError, load_policy

    try:
        trained_for, configs, act = load_policy(path)
    except PolicyError as e:
        raise UserError(str(e)) from None
    if to_json(trained_for) != to_json(g):
        raise UserError(f"--policy {path}: trained for another body than {what}")
    return configs, act


@dataclasses.dataclass(frozen=True)
class Export:
    """Write a genome's body as a standalone MJCF file (loads in MuJoCo and its viewer)."""

    file: Annotated[Path, tyro.conf.Positional]
    """Genome file."""
    output: Annotated[Path, tyro.conf.arg(aliases=("-o",))] = Path("robot.xml")
    """Where to write the MJCF."""
    glb: Path | None = None
    """Also write the body as a GLB mesh: a box per module in its colour, a cone per nozzle."""
    stl: Path | None = None
    """Also write the body as one STL solid."""
    png: Path | None = None
    """Also write a three-quarter view of the body with a legend of module types."""
    genome: GenomeConfig = GenomeConfig()
    morphology: MorphologyConfig = MorphologyConfig()
    physics: PhysicsConfig = PhysicsConfig()

    def run(self) -> int:
        from spacemod_mjx import mjcf
        from spacemod_mjx.io import atomic_write_text

        g = _load_genome(self.file, self.genome)
        extra = {k: p for k, p in (("glb", self.glb), ("stl", self.stl), ("png", self.png)) if p is not None}
        for path in (self.output, *extra.values()):
            _check_output(path)
        atomic_write_text(self.output, mjcf.standalone_xml(g, self.morphology, self.physics,
                                                            name=self.file.stem))
        print(f"wrote {self.output}")
        if extra:
            from spacemod_mjx import meshes

            scene = meshes.body_scene(g, self.morphology)
            for kind, path in extra.items():
                if kind == "png":
                    meshes.write_png(scene, path, title=self.file.stem)
                else:
                    meshes.write(scene, path, kind)
                print(f"wrote {path}")
        return 0


@dataclasses.dataclass(frozen=True)
class Simulate:
    """Run exactly N control intervals of one body and save the trajectory (ECI, float64)."""

    file: Annotated[Path, tyro.conf.Positional]
    """Genome file."""
    env: Literal["feenv", "meenv"] = "feenv"
    """Task environment: feenv (free-floating evader) or meenv (it flees at T_maxe during its burns)."""
    policy: str = "zero"
    """zero (no thrust), random (uniform demands), or a trained policy directory."""
    steps: int = 58
    """Control intervals to run (58 x 100 s is one orbit); episode ends are ignored."""
    seed: int = 0
    out: Path = Path("traj.npz")
    """Output .npz: t, r_p, v_p, r_e, v_e, q_p, w_p, fuel_used."""
    genome: GenomeConfig = GenomeConfig()
    morphology: MorphologyConfig = MorphologyConfig()
    physics: PhysicsConfig = PhysicsConfig()
    task: TaskConfig = TaskConfig()

    def run(self) -> int:
        from spacemod_mjx import simulate

        if self.steps < 1:
            raise UserError(f"--steps must be at least 1, got {self.steps}")
        horizon = self.steps * self.physics.control_interval
        if horizon > MAX_SIMULATED_TIME:
            raise UserError(f"--steps {self.steps} simulates {horizon:g} s; at most {MAX_SIMULATED_TIME:g} s "
                            f"are supported (the reference-orbit phase is exact in float32 up to there)")
        g = _load_genome(self.file, self.genome)
        policy, morph, phys, task = self.policy, self.morphology, self.physics, self.task
        if policy not in ("zero", "random"):
            if not Path(policy).is_dir():
                raise UserError(f"--policy {policy!r}: expected zero, random or an existing policy directory")
            configs, policy = _trained_policy(Path(self.policy), g, self.file)
            # The policy only makes sense in the world it was trained in.
            morph, phys, task = configs["morphology"], configs["physics"], configs["task"]
        _check_output(self.out)
        report = simulate.simulate(g, self.env, policy, self.steps, self.seed, self.out, morph, phys, task)
        print(report)
        return 0


@dataclasses.dataclass(frozen=True)
class Evolve:
    """Evolve bodies with the outer loop and train each with population PPO.

    Every flag below --preset starts at the preset's value (``--preset paper
    --help`` shows them), so ``--preset quick --generations 10 --ppo.total-steps
    200000`` changes only those two.
    """

    preset: Literal["smoke", "quick", "paper"] = "smoke"
    """smoke: minutes on a laptop CPU; quick: ~45 min on a CPU; paper: the paper's scale (GPU)."""
    out: Path = Path("runs/smoke")
    """Run directory (must not exist yet, or be empty)."""
    resume: Path | None = None
    """Continue the killed (or finished) run in this directory, with the
    configuration it was started with; no other flag may be given but
    --generations, which extends it (the generations already run are kept)."""
    time_limit: float | None = None
    """Seconds this call may take (a batch job's limit): it stops before a
    generation that would end later, judged by the last generation's time,
    and exits with 75; --resume then goes on. The first generation always runs."""
    config: Annotated[EvolveConfig, tyro.conf.arg(name="")] = named_preset("smoke")
    cluster: ClusterConfig = ClusterConfig()
    """Several processes (hosts) sharing the population; see cluster.py."""

    def run(self) -> int:
        start = time.monotonic()
        _check_time_limit(self.time_limit, self.cluster)
        from spacemod_mjx import cluster

        cluster.initialize(self.cluster)   # before evolve: its imports already make arrays
        from spacemod_mjx import evolve

        writer = cluster.is_writer()
        log = print if writer else (lambda _: None)
        try:
            if self.resume is not None:
                cfg = dataclasses.replace(evolve.load_config(self.resume), generations=self.config.generations)
                out = self.resume
            else:
                cfg, out = self.config, self.out
                if writer:
                    _new_run_dir(out)
            evaluator = _time_limited(evolve.ppo_evaluator(cfg, log), self.time_limit, start)
            state = evolve.run(cfg, out, evaluator, resume=self.resume is not None, log=log, write=writer)
        except evolve.RunError as e:
            raise UserError(str(e)) from None
        except evolve.TimeLimitReached as e:
            return _stopped(e, "evolve", out, self.time_limit)
        if not writer:
            return 0
        best = evolve.best_index(state.scores.fitness)
        print(f"done: best fitness {state.scores.fitness[best]:.1f} (id {int(state.ids[best])}); "
              f"{out}/best/genome.json and {out}/best/robot.xml")
        warning = evolve.best_never_caught(state, cfg)
        if warning:
            print(warning)
        return 0


@dataclasses.dataclass(frozen=True)
class Sweep:
    """Several evolutions, every algorithm x seed, trained together: one
    population program per generation for all their children (sweep.py).

    Every flag below --preset starts at the preset's value, as for evolve;
    --algos and --seeds replace --algo and --seed.
    """

    preset: Literal["smoke", "quick", "paper"] = "smoke"
    """smoke: minutes on a laptop CPU; quick: a CPU hour per run; paper: the paper's scale (GPU)."""
    out: Path = Path("runs/sweep")
    """Sweep directory (must not exist yet, or be empty): one run directory per
    algorithm and seed (with --also, one such sweep directory per environment)."""
    algos: tuple[Literal["ega", "ga", "random", "nsga2"], ...] = ("ega", "ga", "random")
    """Outer loops to compare (paper section 4.3: ega ga random)."""
    seeds: tuple[int, ...] = (0, 1, 2)
    also: tuple[str, ...] = ()
    """Sweeps of other environments trained in the same program, as
    ENV:ALGO[,ALGO...] (feenv:ega): --out then holds one sweep per
    environment, OUT/<env>/, each with this configuration and these seeds.
    On a GPU both environments together cost little more than the larger
    sweep alone (paper section 4.2 and 4.3 at once: --env meenv --also feenv:ega)."""
    resume: Path | None = None
    """Continue the killed (or finished) sweep in this directory, with its own
    configuration (no other flag may be given but --generations, which extends
    every run, --episodes and --summary)."""
    episodes: int = 256
    """Fresh episodes on which each algorithm's best body flies its trained policy (0: none)."""
    summary: Path | None = None
    """Also merge the summary, under the environment's key, into this JSON file
    (results/summary.json holds both environments)."""
    time_limit: float | None = None
    """Seconds this call may take (a batch job's limit): it stops before a
    generation that would end later, judged by the last generation's time,
    and exits with 75; --resume then goes on. The first generation always runs."""
    config: Annotated[EvolveConfig, tyro.conf.arg(name="")] = named_preset("smoke")
    cluster: ClusterConfig = ClusterConfig()
    """Several processes (hosts) sharing the population, as for evolve; see cluster.py."""

    def run(self) -> int:
        start = time.monotonic()
        _check_time_limit(self.time_limit, self.cluster)
        if self.episodes < 0:
            raise UserError(f"--episodes must be at least 0, got {self.episodes}")
        if self.summary is not None:
            _check_output(self.summary)
        from spacemod_mjx import cluster

        cluster.initialize(self.cluster)   # before the imports below, which make arrays
        from spacemod_mjx import evolve, policy_io, sweep

        writer = cluster.is_writer()
        log = print if writer else (lambda _: None)
        try:
            parts, out = self._parts(sweep, writer)
            evaluator = _time_limited(evolve.ppo_evaluator(parts[0].base, log), self.time_limit, start)
            if out is None:
                (states,) = sweep.run_parts(parts, evaluator, resume=self.resume is not None, log=log, write=writer)
                per_part = [states]
            else:
                per_part = sweep.run_group(parts, out, evaluator, resume=self.resume is not None, log=log,
                                           write=writer)
            if not writer:
                # The rest flies the best policies and draws, on this host alone.
                return 0
            written, summaries = [], []
            for part, states in zip(parts, per_part):
                base, algos, seeds = part.base, part.algos, part.seeds
                written += sweep.plot(part.out, base, algos, seeds)
                summary = sweep.summarize(part.out, states, base, algos, seeds, self.episodes)
                written += sweep.write_summary(part.out, summary, self.summary)
                written.append(sweep.write_comparison(part.out, base, algos, seeds, summary))
                summaries.append(summary)
        except (evolve.RunError, policy_io.PolicyError) as e:
            raise UserError(str(e)) from None
        except evolve.TimeLimitReached as e:
            return _stopped(e, "sweep", self.resume or self.out, self.time_limit)
        for summary in summaries:
            for env, entries in summary.items():
                for algo, entry in entries.items():
                    best = [b for b in entry["final_best_fitness"] if b is not None]
                    line = f"{env} {algo}: final best fitness {np.mean(best):.1f} (mean of {len(best)} seeds)" \
                        if best else f"{env} {algo}: no finite fitness"
                    if entry.get("best_success_rate") is not None:
                        line += (f"; best body {entry['best_run']} id {entry['best_id']}: success "
                                 f"{entry['best_success_rate']:.1%} over {entry['eval_episodes']} episodes")
                    print(line)
        print("wrote " + ", ".join(map(str, dict.fromkeys(written))))
        return 0

    def _parts(self, sweep, writer: bool) -> tuple[list, Path | None]:
        """(the sweeps to run, the group directory or None for a lone sweep)."""
        if self.resume is not None:
            if sweep.is_group(self.resume):
                parts = sweep.load_group(self.resume)
                out = self.resume
            else:
                base, algos, seeds = sweep.load(self.resume)
                parts, out = [sweep.Part(base, tuple(algos), tuple(seeds), self.resume)], None
            return [dataclasses.replace(p, base=dataclasses.replace(p.base, generations=self.config.generations))
                    for p in parts], out
        base, algos, seeds = self.config, self.algos, self.seeds
        if not self.also:
            sweep.plan(base, algos, seeds)
            parts, out = [sweep.Part(base, tuple(algos), tuple(seeds), self.out)], None
        else:
            parts, out = sweep.group(base, algos, seeds, sweep.parse_also(self.also), self.out), self.out
        if writer:
            _new_run_dir(self.out)
        return parts, out


def _check_time_limit(seconds: float | None, cluster: ClusterConfig) -> None:
    if seconds is None:
        return
    if not seconds > 0:
        raise UserError(f"--time-limit must be a positive number of seconds, got {seconds}")
    if cluster.num_processes > 1:
        # Each process would judge the time alone and they could stop at different generations.
        raise UserError("--time-limit is for one process; a cluster's processes could stop apart")


def _time_limited(evaluator, seconds: float | None, start: float):
    from spacemod_mjx import evolve

    return evaluator if seconds is None else evolve.time_limited(evaluator, seconds, start)


def _stopped(e, command: str, out: Path, seconds: float) -> int:
    # The generation's "training" line is already out: say that it did not start.
    print(f"spacemod: stopped before training that generation, to end within --time-limit {seconds:g} s "
          f"({e}); continue with: spacemod {command} --resume {out}", file=sys.stderr)
    return TIME_LIMIT


def _preset_defaults(args: list[str], command: type, out: str = "{}", resume_flags: tuple[str, ...] = (),
                     replaced: tuple[str, ...] = ()):
    """The command's defaults for these flags: the named preset's config, so
    that every other flag overrides the preset rather than a global default.
    ``out``: the default folder under runs/ ({} is the preset); ``replaced``:
    config flags the command takes in plural form instead (--seed: --seeds)."""
    name = _flag_value(args, "--preset") or "smoke"
    if name not in PRESETS:
        raise UserError(f"--preset {name!r}: expected one of {', '.join(PRESETS)}")
    config = named_preset(name)
    resume = _flag_value(args, "--resume")
    if resume is not None:
        allowed = ("--resume", "--generations", "--help", "-h", *resume_flags)
        extra = [a for a in args if a.startswith("--") and a.split("=")[0] not in allowed
                 and not a.startswith("--cluster.")]
        if extra:
            raise UserError(f"--resume takes the run's own configuration; drop {extra[0].split('=')[0]}")
        # The saved count is the default, so that run() can tell a given --generations from none.
        saved = _saved_generations(Path(resume), command)
        if saved is not None:
            config = dataclasses.replace(config, generations=saved)
    for flag in replaced:
        if _flag_index(args, flag) is not None:
            raise UserError(f"{flag}: a {command.__name__.lower()} takes {flag}s (one or more)")
    return command(preset=name, out=Path("runs") / out.format(name), config=config)


def _flag_index(args: list[str], flag: str) -> int | None:
    """Where ``flag`` is given (as ``flag value`` or ``flag=value``), or None."""
    return next((i for i, a in enumerate(args) if a == flag or a.startswith(flag + "=")), None)


def _flag_value(args: list[str], flag: str) -> str | None:
    i = _flag_index(args, flag)
    if i is None:
        return None
    if "=" in args[i]:
        return args[i].split("=", 1)[1]
    return args[i + 1] if i + 1 < len(args) else None


def _saved_generations(directory: Path, command: type) -> int | None:
    """The generation count a run (or sweep) directory was saved with; None
    where it cannot be read (run() then reports why, with the same loaders it
    resumes with)."""
    try:
        if command is Sweep:
            saved = json.loads((directory / "sweep.json").read_text())["base"]["config"]["generations"]
        else:
            saved = json.loads((directory / "config.json").read_text())["config"]["generations"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return saved if isinstance(saved, int) and saved >= 0 else None


@dataclasses.dataclass(frozen=True)
class Train:
    """Train one PPO policy per genome, all in one compiled program; write DIR/member_<i>/ checkpoints."""

    files: Annotated[tuple[Path, ...], tyro.conf.Positional]
    """Genome files; member i is the i-th file."""
    env: Literal["feenv", "meenv"] = "feenv"
    steps: int = 800_000
    """Environment steps per member (sets --ppo.total-steps)."""
    seed: int = 0
    out: Path = Path("policies")
    """Output directory; member_<i>/ subdirectories are replaced atomically."""
    genome: GenomeConfig = GenomeConfig()
    morphology: MorphologyConfig = MorphologyConfig()
    physics: PhysicsConfig = PhysicsConfig()
    task: TaskConfig = TaskConfig()
    ppo: PPOConfig = PPOConfig()

    def run(self) -> int:
        import numpy as np

        from spacemod_mjx import ppo

        if not self.files:
            raise UserError("give at least one genome file")
        if self.steps < 1:
            raise UserError(f"--steps must be at least 1, got {self.steps}")
        gs = [_load_genome(f, self.genome) for f in self.files]
        _make_output_dir(self.out)
        cfg = dataclasses.replace(self.ppo, total_steps=self.steps)
        res = ppo.train(self.seed, gs, self.env, cfg, self.task, self.physics, self.morphology, shard=True)
        configs = {"ppo": cfg, "task": self.task, "physics": self.physics, "morphology": self.morphology,
                   "genome": self.genome}
        paths = ppo.save_result(self.out, res, gs, self.env, configs)
        for f, path, F, failed in zip(self.files, paths, res.F, res.failed):
            print(f"{path}: {f} F = {'NaN (failed)' if failed else f'{F:.2f}' if np.isfinite(F) else 'NaN'}")
        print(f"trained {len(gs)} member(s), {cfg.num_updates * cfg.steps_per_update} steps each, "
              f"in {res.wall:.0f} s")
        return 0


@dataclasses.dataclass(frozen=True)
class Eval:
    """Run fresh episodes with each trained policy (deterministic) and report success, return, fuel, time."""

    dir: Annotated[Path, tyro.conf.Positional]
    """A checkpoint (member_<i>/) or a `spacemod train` output directory (its
    members fly their episodes together, as one compiled program)."""
    episodes: int = 256
    seed: int = 0
    json: bool = False
    """Print JSON: one object for a checkpoint, {"members": [...]} for an output directory."""

    def run(self) -> int:
        from spacemod_mjx import policy_io
        from spacemod_mjx.envs import pursuit

        if self.episodes < 1:
            raise UserError(f"--episodes must be at least 1, got {self.episodes}")
        if not self.dir.exists():
            raise UserError(f"{self.dir}: no such directory")
        single = (self.dir / "policy.json").exists()
        try:
            dirs = policy_io.member_dirs(self.dir)
            if single:
                g, conf, act = policy_io.load_policy(self.dir)
                env = pursuit.for_genome(conf["env"], g, conf["task"], conf["physics"], conf["morphology"])
                envs, reports = [conf["env"]], [policy_io.evaluate(env, act, self.episodes, self.seed)]
            else:
                cks = [policy_io.load_member(d) for d in dirs]
                envs = [ck.env for ck in cks]
                reports = policy_io.evaluate_checkpoints(cks, self.episodes, self.seed)
        except policy_io.PolicyError as e:
            raise UserError(str(e)) from None
        rows = [{"member": str(d), "env": e, **r} for d, e, r in zip(dirs, envs, reports)]
        if self.json:
            print(json.dumps(rows[0] if single else {"members": rows}))
        else:
            for r in rows:
                t, e, near = r["mean_capture_time"], r["ended"], r["median_closest_failure"]
                misses = ("" if near is None else
                          f"; not captured: {e['tank_empty']:.0%} with an empty tank, {e['out_of_bounds']:.0%} out "
                          f"of bounds, {e['time_limit']:.0%} at the time limit, closest approach {near:.0f} m (median)")
                print(f"{r['member']}: {r['env']} success {r['success_rate']:.1%} return {r['mean_return']:.1f} "
                      f"fuel {r['mean_fuel_used']:.3f} kg capture {'-' if t is None else f'{t:.0f} s'} "
                      f"({r['episodes']} episodes{misses})")
        return 0


@dataclasses.dataclass(frozen=True)
class Retrain:
    """Train a run's final best body again from scratch, several times and as long as asked, keep the
    training of the highest F, and fly every training's policy on fresh episodes.

    For a paper-preset run the defaults (16 x 3.2M steps) take about two minutes on one GPU."""

    path: Annotated[Path, tyro.conf.Positional]
    """A run directory (spacemod evolve, or one run of a sweep)."""
    steps: int | None = None
    """Environment steps per training; default four times the run's own (3.2M
    for the paper preset's 800k). The run's PPO config otherwise."""
    trainings: int = 16
    """Trainings from scratch, all in one program; training i has the key ppo.member_keys(seed, K)[i]."""
    seed: int = 0
    episodes: int = 256
    """Fresh episodes each trained policy flies (the same for all)."""
    episode_seed: int = 1000
    out: Path | None = None
    """Output directory, replaced whole when done; default PATH/retrained."""

    def run(self) -> int:
        import shutil
        import time

        import jax

        from spacemod_mjx import evolve, genome_json, mjcf, policy_io, report, retrain
        from spacemod_mjx.io import atomic_write_text, move_into_place, staging_dir

        if (self.steps is not None and self.steps < 1) or self.trainings < 1 or self.episodes < 1:
            raise UserError("--steps, --trainings and --episodes must be at least 1")
        if (self.path / "sweep.json").is_file():
            raise UserError(f"{self.path}: a sweep, not a run; give one of its runs (PATH/<algo>-seed<k>), "
                            "or use scripts/retrain_best.py for all of them")
        try:
            best = retrain.best_of(report.load(self.path))
        except (evolve.RunError, genome_json.GenomeError) as e:
            raise UserError(str(e)) from None
        out = self.out or self.path / "retrained"
        _make_output_dir(out.parent)
        if out.exists() and not out.is_dir():
            raise UserError(f"{out}: exists and is not a directory")
        cfg = best.run.cfg
        configs = {**retrain.shared_configs([best]), "genome": cfg.genome}
        steps = 4 * cfg.ppo.total_steps if self.steps is None else self.steps
        configs["ppo"] = dataclasses.replace(cfg.ppo, total_steps=steps)
        print(f"{self.path}: final best id {best.record['id']} (MA {best.record['fitness']:.1f}, F "
              f"{best.record['F']:.1f}; {len(best.design_F)} training(s) of its design in the run), "
              f"{self.trainings} training(s) of {configs['ppo'].num_updates * configs['ppo'].steps_per_update} "
              f"steps on {cfg.env}")
        res = retrain.train(self.seed, [best], self.trainings, configs)
        t0 = time.perf_counter()
        reports = retrain.evaluate(res, [best], self.trainings, configs, self.episodes, self.episode_seed)
        eval_wall = time.perf_counter() - t0
        k = retrain.kept(np.where(res.failed, np.nan, res.F))
        if k is None:
            raise UserError(f"{self.path}: every training failed (NaN); nothing to keep")
        finite = lambda x: float(x) if np.isfinite(x) else None
        success = np.array([np.nan if r is None else r["success_rate"] for r in reports])
        command = (f"spacemod retrain {self.path} --steps {steps} --trainings {self.trainings} --seed "
                   f"{self.seed} --episodes {self.episodes} --episode-seed {self.episode_seed}")
        doc = {"command": command, "run": str(self.path), "id": best.record["id"], "env": cfg.env, "steps": steps,
               "seed": self.seed, "episodes": self.episodes, "episode_seed": self.episode_seed,
               "device": str(jax.devices()[0].device_kind), "train_wall_s": res.wall, "eval_wall_s": eval_wall,
               "record": {key: best.record[key] for key in ("fitness", "F", "success_rate")},
               "design_F": best.design_F, "kept": k,
               "trainings": [{"F": finite(res.F[i]), "training_success": finite(res.success_rate[i]),
                              "failed": bool(res.failed[i]), "eval": reports[i]} for i in range(self.trainings)]}
        tmp = staging_dir(out.parent, out.name)
        try:
            members = jax.device_get(res.members)
            genomes = [best.genome] * self.trainings
            policy_io.save_trained([tmp / "policy"], [k], res, members, genomes, [cfg.env] * self.trainings,
                                   configs)
            genome_json.save(tmp / "genome.json", best.genome, name=f"id-{best.record['id']}")
            atomic_write_text(tmp / "robot.xml", mjcf.standalone_xml(best.genome, cfg.morphology, cfg.physics,
                                                                     name=f"best-id-{best.record['id']}"))
            atomic_write_text(tmp / "trainings.json", json.dumps(doc, indent=1))
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        move_into_place(tmp, out)
        ok = success[np.isfinite(success)]
        print(f"kept training {k} of {self.trainings} (F {res.F[k]:.1f}, the highest): success "
              f"{success[k]:.1%} on {self.episodes} fresh episodes; over all trainings {ok.mean():.1%} "
              f"({ok.min():.1%}-{ok.max():.1%}), {int((ok >= 0.9).sum())} of {ok.size} at 90 % or above")
        print(f"wrote {out}/ (policy/, genome.json, robot.xml, trainings.json)")
        return 0


@dataclasses.dataclass(frozen=True)
class Render:
    """Render one episode off-screen as an MP4: the body, its plumes, the evader, time, distance and fuel."""

    source: Annotated[Path, tyro.conf.Positional]
    """A genome file, or a run directory (its best body with its trained policy)."""
    env: Literal["feenv", "meenv"] | None = None
    """Task environment; default: the policy's, else feenv."""
    policy: Path | None = None
    """A policy checkpoint (spacemod train / RUN/policies/<id>); default for a
    genome: the hand-made coast law of reference.py."""
    seed: int = 0
    out: Path = Path("rollout.mp4")
    genome: GenomeConfig = GenomeConfig()

    def run(self) -> int:
        import jax

        from spacemod_mjx import render
        from spacemod_mjx.envs import pursuit

        _check_output(self.out)
        policy = self.policy
        if self.source.is_dir():
            policy = policy or self.source / "best" / "policy"
            if not (self.source / "best" / "genome.json").is_file():
                raise UserError(f"{self.source}: not a run directory with a best body (no best/genome.json)")
            g = _load_genome(self.source / "best" / "genome.json", self.genome)
        else:
            g = _load_genome(self.source, self.genome)
        if policy is not None:
            configs, act = _trained_policy(policy, g, self.source)
            env = pursuit.for_genome(self.env or configs["env"], g, configs["task"], configs["physics"],
                                     configs["morphology"])
            control, morph = (lambda s: act(s.obs)), configs["morphology"]
        else:
            env = pursuit.for_genome(self.env or "feenv", g)
            control, morph = render.reference_control(env), MorphologyConfig()
        tr = render.track(env, control, jax.random.PRNGKey(self.seed))
        render.write_mp4(self.out, render.frames(g, tr, morph, env.phys))
        print(f"wrote {self.out}: {len(tr.time)} frames, {'captured' if tr.success else 'not captured'} "
              f"at {tr.time[-1]:.0f} s, {tr.fuel[-1]:.2f} kg of fuel")
        return 0


@dataclasses.dataclass(frozen=True)
class Report:
    """Figures of a run (paper Figs. 6-12) in RUN/plots/ and one offline page, RUN/report.html."""

    runs: Annotated[tuple[Path, ...], tyro.conf.Positional]
    """Run directories of spacemod evolve. Each gets its own figures and page."""
    labels: tuple[str, ...] = ()
    """With several runs: one label per run for the comparison figure; runs
    with the same label are seeds of one framework. Default: their algorithm."""
    compare: Path | None = None
    """With several runs: where the comparison figure goes (default:
    plots/frameworks.png in the first run)."""
    seed: int = 0
    """Episode seed of the trajectory figure."""
    trajectories: bool = True
    """Fly the first and final best body for the trajectory figure
    (--no-trajectories skips it: it compiles two episodes)."""

    def run(self) -> int:
        from spacemod_mjx import evolve, policy_io, report

        if not self.runs:
            raise UserError("give at least one run directory")
        if self.labels and len(self.labels) != len(self.runs):
            raise UserError(f"--labels: {len(self.labels)} labels for {len(self.runs)} runs")
        if self.compare is not None:
            _check_output(self.compare)
        try:
            runs = [report.load(r) for r in self.runs]
        except evolve.RunError as e:
            raise UserError(str(e)) from None
        for r in runs:
            try:
                written = report.report(r, self.seed, self.trajectories)
            except policy_io.PolicyError as e:
                raise UserError(str(e)) from None
            print(f"wrote {len(written) - 1} figures in {r.path / 'plots'} and {written[-1]}")
        if len(runs) > 1:
            out = self.compare or runs[0].path / "plots" / "frameworks.png"
            report.plot_frameworks(runs, out, list(self.labels) or None, f"{runs[0].cfg.env}")
            print(f"wrote {out}")
        return 0


@dataclasses.dataclass(frozen=True)
class Pack:
    """A small copy of a run or sweep that resumes and reports as the original
    does: every file but the trained policies no figure reads."""

    source: Annotated[Path, tyro.conf.Positional]
    """A run directory of spacemod evolve, or a sweep (or group) directory of spacemod sweep."""
    dest: Annotated[Path, tyro.conf.Positional]
    """Where the copy goes: a new directory, or an empty one."""

    def run(self) -> int:
        from spacemod_mjx import evolve, pack

        try:
            pack.pack(self.source, self.dest)
        except evolve.RunError as e:
            raise UserError(str(e)) from None
        return 0


@dataclasses.dataclass(frozen=True)
class Bench:
    """Measure this machine: physics, population training and one generation, against brax's ppo.train."""

    quick: bool = False
    """A small scale for a CPU (about two minutes on two cores) instead of the
    full one (paper settings; for a GPU, tens of minutes)."""
    json: bool = False
    """Print the results as one JSON object (progress goes to stderr)."""
    out: Path | None = None
    """Also write the JSON to this file, atomically."""
    env: Literal["feenv", "meenv"] = "meenv"
    seed: int = 0
    parts: tuple[Literal["physics", "training", "generation", "brax"], ...] = (
        "physics", "training", "generation", "brax")
    """The measurements to make (the others are null in the JSON), e.g.
    --parts training brax: the full scale takes longer than some machines
    may run one command."""

    def run(self) -> int:
        import jax

        from spacemod_mjx import benchmarks
        from spacemod_mjx.io import atomic_write_text

        if self.out is not None:
            _check_output(self.out)
        scale = "quick" if self.quick else "full"
        log = lambda line: print(line, file=sys.stderr if self.json else sys.stdout, flush=True)
        log(f"spacemod bench ({scale}) on {jax.devices()[0].device_kind}")
        if not self.parts:
            raise UserError("--parts: name at least one of physics, training, generation, brax")
        r = benchmarks.suite(benchmarks.SCALES[scale], self.seed, self.parts, self.env, log)
        every = tuple(self.parts) == benchmarks.PARTS
        r["command"] = "spacemod bench" + (" --quick" if self.quick else "") + (
            "" if every else " --parts " + " ".join(self.parts)) + (f" --env {self.env}" if self.env != "meenv" else "")
        text = json.dumps(r, indent=1, default=float)
        if self.out is not None:
            atomic_write_text(self.out, text)
        if self.json:
            print(json.dumps(r, default=float))
        return 0


COMMANDS = {
    "evolve": Evolve,
    "sweep": Sweep,
    "validate": Validate,
    "export": Export,
    "simulate": Simulate,
    "train": Train,
    "eval": Eval,
    "retrain": Retrain,
    "render": Render,
    "report": Report,
    "pack": Pack,
    "bench": Bench,
}


def _one_line(panel: str) -> str:
    """tyro reports a bad flag as a boxed panel; keep its sentences, on one line."""
    keep = []
    for line in panel.splitlines():
        text = line.strip().strip("╭╮╰╯│").strip()
        if not text or set(text) <= set("─ ") or text.startswith("For full helptext"):
            continue
        keep.append(text)
    text = " ".join(keep[1:] if len(keep) > 1 else keep)
    text = text.replace("__tyro-dummy-inner__.", "")
    # The panel repeats the flag's help text after the error itself.
    text = re.split(r"Argument helptext:|For full helptext", text)[0]
    return re.sub(r"\s+", " ", text).strip()


def _repeated_flag(args: list[str]) -> str | None:
    """The first flag given twice. The parser would keep the last one alone,
    which for a list flag (``--seeds 0 --seeds 1``) silently drops values."""
    seen = set()
    for arg in args:
        if arg == "--":
            break
        if arg.startswith("--"):
            name = arg.split("=", 1)[0].replace("_", "-")
            if name in seen:
                return name
            seen.add(name)
    return None


def parse(args: list[str]):
    """Flags -> a sub-command dataclass, or UserError with one line."""
    twice = _repeated_flag(args)
    if twice:
        raise UserError(f"{twice} is given twice; give all of its values after one {twice} "
                        f"(the parser would keep only the last)")
    captured = io.StringIO()
    try:
        with contextlib.redirect_stderr(captured):
            if args[:1] == ["evolve"]:
                return tyro.cli(Evolve, args=args[1:], default=_preset_defaults(args[1:], Evolve, resume_flags=("--time-limit",)), prog="spacemod evolve")
            if args[:1] == ["sweep"]:
                defaults = _preset_defaults(args[1:], Sweep, "sweep-{}", ("--episodes", "--summary", "--time-limit"),
                                            ("--algo", "--seed"))
                return tyro.cli(Sweep, args=args[1:], default=defaults, prog="spacemod sweep")
            return tyro.extras.subcommand_cli_from_dict(COMMANDS, prog="spacemod", args=args)
    except SystemExit as e:
        if e.code in (0, None):
            raise
        raise UserError(f"{_one_line(captured.getvalue())} (see spacemod --help)") from None
    except ValueError as e:    # a config's own check, where tyro lets it through
        raise UserError(str(e)) from None


def main(argv: list[str] | None = None) -> int:
    """Exit codes: 0 done, 1 the machine failed the job (a disk full, a folder
    gone), 2 bad input, 75 stopped by --time-limit, to be resumed, 130
    interrupted (README, "Exit codes")."""
    args = sys.argv[1:] if argv is None else argv
    try:
        command = parse(args)
        # The benchmarks report compilation times, the baseline's included,
        # so they compile afresh.
        if not isinstance(command, Bench):
            from spacemod_mjx import compile_cache

            compile_cache.enable()
        return command.run()
    except UserError as e:
        print(f"spacemod: error: {e}", file=sys.stderr)
        return USER_ERROR
    except KeyboardInterrupt:
        print(f"spacemod: interrupted{_resume_hint(args)}", file=sys.stderr)
        return INTERRUPTED
    except OSError as e:
        # Every result is written atomically, so what is on disk is whole.
        where = f"{e.filename}: " if e.filename else ""
        print(f"spacemod: error: {where}{e.strerror or e}{_resume_hint(args)}", file=sys.stderr)
        return FAILED


def _resume_hint(args: list[str]) -> str:
    """'; resume with ...' for an evolution, whose run directory is whole."""
    if args[:1] not in (["evolve"], ["sweep"]):
        return ""
    for flag in ("--resume", "--out"):
        if flag in args and args.index(flag) + 1 < len(args):
            return f"; continue with: spacemod {args[0]} --resume {args[args.index(flag) + 1]}"
    return ""


if __name__ == "__main__":
    sys.exit(main())
