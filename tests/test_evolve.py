"""The evolution application: run directory, records, checkpoints, resume."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
import types

import numpy as np
import pytest

from spacemod_mjx import evolve, genome_json

CFG = evolve.EvolveConfig(algo="ega", env="feenv", population=8, children=4, generations=3, n_init=6, seed=1)


def run(out, cfg=CFG, **kw):
    return evolve.run(cfg, out, evolve.standin_evaluator, log=lambda s: None, **kw)


def records(out):
    return [json.loads(l) for l in (out / "generations.jsonl").read_text().splitlines()]


def tensorboard_scalars(folder):
    """{tag: [(step, value)]} from the TFRecord event files in ``folder``."""
    import struct

    from tensorboardX.proto import event_pb2

    out = {}
    for path in sorted(folder.glob("events.out.tfevents.*")):
        data = path.read_bytes()
        i = 0
        while i < len(data):
            (n,) = struct.unpack("<Q", data[i:i + 8])
            ev = event_pb2.Event.FromString(data[i + 12:i + 12 + n])
            i += 12 + n + 4
            for v in ev.summary.value:
                out.setdefault(v.tag, []).append((ev.step, v.simple_value))
    return out


def test_run_directory_contents(tmp_path):
    out = tmp_path / "run"
    state = run(out)
    recs = records(out)
    assert len(recs) == CFG.population + CFG.generations * CFG.children
    assert len({r["id"] for r in recs}) == len(recs)
    ids = {r["id"] for r in recs}
    for r in recs:
        assert set(r) >= {"generation", "id", "parents", "genome", "fitness", "f_s", "f_c", "f_m", "F",
                          "success_rate", "fuel_used"}
        assert "train_seconds" not in r      # wall times live in timings.jsonl
        assert all(p in ids and p < r["id"] for p in r["parents"])
        genome_json.from_json(r["genome"])  # every recorded genome is valid
        assert (r["generation"] == 0) == (r["parents"] == [])
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == [f"gen_{g:04d}.npz" for g in range(4)]
    assert (out / "best" / "genome.json").exists() and (out / "best" / "robot.xml").exists()
    assert (out / "plots" / "fitness.png").stat().st_size > 1000
    best = tensorboard_scalars(out / "tensorboard")["fitness/best"]
    assert [g for g, _ in best] == list(range(4))
    assert max(v for _, v in best) == pytest.approx(max(r["fitness"] for r in recs if r["fitness"] is not None),
                                                    rel=1e-6)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["format"] == evolve.RUN_FORMAT and cfg["config"]["algo"] == "ega"
    assert state.population.types.shape[0] == CFG.population


def test_derived_outputs_are_throttled_but_always_final(tmp_path, monkeypatch):
    """Within REDRAW_EVERY_S the figure and the events are rebuilt once, for
    the first generation, and then for the last one, whole; the records and
    checkpoints go on every generation."""
    drawn = []
    real = evolve.plot_fitness
    monkeypatch.setattr(evolve, "plot_fitness", lambda out, history: (drawn.append(len(history)), real(out, history)))
    monkeypatch.setattr(evolve, "REDRAW_EVERY_S", 3600.0)
    out = tmp_path / "run"
    run(out)
    assert drawn == [1, CFG.generations + 1]
    assert len(tensorboard_scalars(out / "tensorboard")["fitness/best"]) == CFG.generations + 1
    assert len(list((out / "checkpoints").iterdir())) == CFG.generations + 1
    monkeypatch.setattr(evolve, "REDRAW_EVERY_S", 0.0)
    drawn.clear()
    run(tmp_path / "every")
    assert drawn == list(range(1, CFG.generations + 2))


def test_runs_differing_in_seed_or_env_share_their_breeding_programs():
    # A sweep's runs differ in seed and environment; each compiling its own
    # propose and replace cost seconds per run.
    other = dataclasses.replace(CFG, seed=7, env="meenv")
    assert evolve._propose_fn(other) is evolve._propose_fn(CFG)
    assert evolve._replace_fn(other) is evolve._replace_fn(CFG)
    assert evolve._propose_fn(dataclasses.replace(CFG, algo="ga")) is not evolve._propose_fn(CFG)
    assert evolve._propose_fn(dataclasses.replace(CFG, children=2)) is not evolve._propose_fn(CFG)


def test_a_best_body_that_did_not_catch_is_named_with_its_reason():
    empty = {"modules": [{"type": "control"}, {"type": "auxiliary", "parent": 0, "face": "+x"}]}
    fuelled = {"modules": [{"type": "control"}, {"type": "energy", "parent": 0, "face": "+x"}]}

    def state(best_success, genome):
        recs = [{"id": 0, "success_rate": 0.9, "genome": fuelled},
                {"id": 1, "success_rate": best_success, "genome": genome}]
        return evolve.State(generation=0, next_id=2, ids=np.array([0, 1]), population=None,
                            scores=types.SimpleNamespace(fitness=np.array([1.0, 2.0])), records=recs)

    warning = evolve.best_never_caught(state(0.0, empty), CFG)
    assert warning.startswith("warning: the best body (id 1) caught the evader in none of its last 100 training")
    assert "no energy module" in warning and "--task.spent-end-needs-fuel" in warning
    drifts = dataclasses.replace(CFG, task=dataclasses.replace(CFG.task, spent_end_needs_fuel=True))
    assert evolve.best_never_caught(state(0.0, empty), drifts) == \
        "note: the best body (id 1) caught the evader in none of its last 100 training episodes"
    assert evolve.best_never_caught(state(None, fuelled), CFG).startswith("note: ")
    assert evolve.best_never_caught(state(0.25, empty), CFG) is None


def test_same_seed_same_records(tmp_path):
    run(tmp_path / "a")
    run(tmp_path / "b")
    assert (tmp_path / "a" / "generations.jsonl").read_bytes() == (tmp_path / "b" / "generations.jsonl").read_bytes()


def test_breeding_compiled_ahead_is_what_the_loop_runs(tmp_path, monkeypatch):
    # What a run on a GPU does: generation 0 compiles propose and replace on
    # another thread. The loop must find those programs: one per function
    # (shapes given ahead unlike the loop's would start a second) and no
    # jit compilation of its own; the records are those of a plain run.
    from spacemod_mjx import ahead
    monkeypatch.setattr(ahead, "_STARTED", {})     # as in a new process (resumed runs start others)
    monkeypatch.setattr(evolve, "_breeds_ahead", lambda: True)
    run(tmp_path / "ahead")
    for fn in (evolve._propose_fn(CFG), evolve._replace_fn(CFG)):
        assert sum(key[0] is fn for key in ahead._STARTED) == 1 and fn._cache_size() == 0
    monkeypatch.setattr(ahead, "_STARTED", {})
    monkeypatch.setattr(evolve, "_breeds_ahead", lambda: False)
    run(tmp_path / "plain")
    assert (tmp_path / "ahead" / "generations.jsonl").read_bytes() == (tmp_path / "plain" / "generations.jsonl").read_bytes()


def test_refuses_existing_and_mismatched_runs(tmp_path):
    out = tmp_path / "run"
    run(out)
    with pytest.raises(evolve.RunError, match="already exists"):
        run(out)
    with pytest.raises(evolve.RunError, match="different config .*population"):
        run(out, dataclasses.replace(CFG, population=12), resume=True)
    with pytest.raises(evolve.RunError, match="not a run directory"):
        run(tmp_path / "empty", resume=True)


def test_resumes_a_run_made_before_an_option_existed(tmp_path):
    """A run whose config lacks an option this version has ran with its
    default, and resumes; an option this version does not know is refused."""
    out = tmp_path / "run"
    run(out, dataclasses.replace(CFG, generations=1))
    path = out / "config.json"
    saved = json.loads(path.read_text())
    del saved["config"]["task"]["spent_end_needs_fuel"]
    path.write_text(json.dumps(saved))
    assert run(out, resume=True).generation == CFG.generations
    saved["config"]["task"]["an_option_from_the_future"] = 1
    path.write_text(json.dumps(saved))
    with pytest.raises(evolve.RunError, match="different config .*an_option_from_the_future"):
        run(out, resume=True)


class Boom(Exception):
    pass


def test_resume_after_crash_is_identical(tmp_path):
    calls = {"n": 0}

    def crashing(seed, genomes):
        calls["n"] += 1
        if calls["n"] == 3:          # during generation 2
            raise Boom()
        return evolve.standin_evaluator(seed, genomes)

    out = tmp_path / "crash"
    with pytest.raises(Boom):
        evolve.run(CFG, out, crashing, log=lambda s: None)
    run(out, resume=True)
    run(tmp_path / "clean")
    assert (out / "generations.jsonl").read_bytes() == (tmp_path / "clean" / "generations.jsonl").read_bytes()


def test_a_run_stopped_by_its_time_limit_resumes_to_the_same_records(tmp_path):
    def slow(seed, genomes):
        time.sleep(0.2)
        return evolve.standin_evaluator(seed, genomes)

    out = tmp_path / "limited"
    # Generation 0 always runs; generation 1, as long again, would end after 0.3 s.
    with pytest.raises(evolve.TimeLimitReached):
        evolve.run(CFG, out, evolve.time_limited(slow, 0.3, time.monotonic()), log=lambda s: None)
    assert {r["generation"] for r in records(out)} == {0}
    run(out, resume=True)
    evolve.run(CFG, tmp_path / "roomy", evolve.time_limited(evolve.standin_evaluator, 1e6, time.monotonic()),
               log=lambda s: None)
    run(tmp_path / "clean")
    for name in ("limited", "roomy"):
        assert (tmp_path / name / "generations.jsonl").read_bytes() == \
            (tmp_path / "clean" / "generations.jsonl").read_bytes()


def test_evolve_stopped_by_its_time_limit_says_how_to_go_on(tmp_path, monkeypatch, capsys):
    from spacemod_mjx.cli import main

    def slow(seed, genomes):
        time.sleep(0.2)
        return evolve.standin_evaluator(seed, genomes)

    monkeypatch.setattr(evolve, "ppo_evaluator", lambda cfg, log=print: slow)
    out = tmp_path / "run"
    flags = ["--generations", "2", "--population", "6", "--children", "2", "--n-init", "6"]
    assert main(["evolve", "--out", str(out), "--time-limit", "0.3", *flags]) == 75
    err = capsys.readouterr().err
    assert f"continue with: spacemod evolve --resume {out}" in err and len(err.strip().splitlines()) == 1
    assert main(["evolve", "--resume", str(out), "--time-limit", "1e6"]) == 0
    assert {r["generation"] for r in records(out)} == {0, 1, 2}


def test_a_run_extended_on_resume_is_the_longer_run(tmp_path):
    out = tmp_path / "run"
    run(out, dataclasses.replace(CFG, generations=1))
    run(out, CFG, resume=True)
    run(tmp_path / "clean")
    assert (out / "generations.jsonl").read_bytes() == (tmp_path / "clean" / "generations.jsonl").read_bytes()
    assert evolve.load_config(out) == CFG
    with pytest.raises(evolve.RunError, match="has run 3 generations already"):
        run(out, dataclasses.replace(CFG, generations=2), resume=True)


def test_a_run_killed_before_its_first_checkpoint_resumes(tmp_path):
    def crashing(seed, genomes):
        raise Boom()

    out = tmp_path / "crash"
    with pytest.raises(Boom):
        evolve.run(CFG, out, crashing, log=lambda s: None)
    run(out, dataclasses.replace(CFG, generations=2), resume=True)
    run(tmp_path / "clean", dataclasses.replace(CFG, generations=2))
    assert (out / "generations.jsonl").read_bytes() == (tmp_path / "clean" / "generations.jsonl").read_bytes()


def _damaged_run_resumes_to_the_clean_records(tmp_path, damage, warning: str) -> None:
    """A 2-generation run, damaged, then resumed: it warns and ends as an untouched run does."""
    cfg = dataclasses.replace(CFG, generations=2)
    out = tmp_path / "run"
    run(out, cfg)
    damage(out)
    warnings = []
    evolve.run(cfg, out, evolve.standin_evaluator, resume=True, log=warnings.append)
    assert any(warning in w for w in warnings), warnings
    run(tmp_path / "clean", cfg)
    assert (out / "generations.jsonl").read_bytes() == (tmp_path / "clean" / "generations.jsonl").read_bytes()


def test_truncated_newest_checkpoint_falls_back(tmp_path):
    def truncate(out):
        newest = out / "checkpoints" / "gen_0002.npz"
        newest.write_bytes(newest.read_bytes()[:100])
    _damaged_run_resumes_to_the_clean_records(tmp_path, truncate, "gen_0002.npz is unreadable")


def test_a_copy_whose_records_lag_its_checkpoint_resumes_from_the_one_before(tmp_path):
    def copied_mid_commit(out):
        # A copy taken while the run committed generation 2: generations.jsonl
        # copied before the commit, checkpoints/ after it.
        lines = (out / "generations.jsonl").read_text().splitlines(keepends=True)
        (out / "generations.jsonl").write_text("".join(l for l in lines if json.loads(l)["generation"] < 2))
    _damaged_run_resumes_to_the_clean_records(tmp_path, copied_mid_commit,
                                              "gen_0002.npz is newer than generations.jsonl")


SCRIPT = """
import sys, time
from spacemod_mjx import evolve
cfg = evolve.EvolveConfig(algo="ega", env="feenv", population=8, children=4, generations=3, n_init=6, seed=1)
def slow(seed, genomes):
    time.sleep(1.0)
    return evolve.standin_evaluator(seed, genomes)
evolve.run(cfg, sys.argv[1], slow, resume=len(sys.argv) > 2, log=lambda s: None)
"""


def test_kill_9_then_resume(tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(out)])
    deadline = time.time() + 120
    while not (out / "checkpoints" / "gen_0001.npz").exists():
        assert time.time() < deadline and proc.poll() is None
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    subprocess.run([sys.executable, "-c", SCRIPT, str(out), "resume"], check=True)
    run(tmp_path / "clean")
    assert (out / "generations.jsonl").read_bytes() == (tmp_path / "clean" / "generations.jsonl").read_bytes()
    assert not list(out.rglob("*.tmp")) and not list(out.glob(".tensorboard.*"))
    assert tensorboard_scalars(out / "tensorboard") == tensorboard_scalars(tmp_path / "clean" / "tensorboard")


KILL_SCRIPT = """
import os, signal, sys
from pathlib import Path
from spacemod_mjx import evolve, io
cfg = evolve.EvolveConfig(algo="ega", env="feenv", population=8, children=4, generations=3, n_init=6, seed=1)
target, nth, phase = sys.argv[2], int(sys.argv[3]), sys.argv[4]
seen = [0]
plain = io.atomic_write

def dying(path, write):
    if Path(path).name != target:
        return plain(path, write)
    seen[0] += 1
    if seen[0] != nth:
        return plain(path, write)
    def half(tmp):
        write(tmp)
        if phase == "write":          # the temporary file half written
            os.truncate(tmp, os.path.getsize(tmp) // 2)
            os.kill(os.getpid(), signal.SIGKILL)
    plain(path, half)
    os.kill(os.getpid(), signal.SIGKILL)   # phase "rename": the new file just in place

io.atomic_write = evolve.atomic_write = dying
evolve.run(cfg, sys.argv[1], evolve.standin_evaluator, log=lambda s: None)
"""


@pytest.mark.parametrize("target,nth,phase", [("generations.jsonl", 3, "write"), ("generations.jsonl", 3, "rename"),
                                              ("gen_0002.npz", 1, "write"), ("gen_0002.npz", 1, "rename")])
def test_kill_during_an_atomic_write_then_resume(tmp_path, target, nth, phase):
    out = tmp_path / "killed"
    proc = subprocess.run([sys.executable, "-c", KILL_SCRIPT, str(out), target, str(nth), phase])
    assert proc.returncode == -signal.SIGKILL
    run(out, resume=True)
    run(tmp_path / "clean")
    assert (out / "generations.jsonl").read_bytes() == (tmp_path / "clean" / "generations.jsonl").read_bytes()
    assert not list(out.rglob("*.tmp"))
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == [f"gen_{g:04d}.npz" for g in range(4)]


def test_disk_full_mid_write_then_resume(tmp_path, monkeypatch):
    from spacemod_mjx import io

    plain = io.atomic_write

    def full(path, write):
        if path.name == "gen_0002.npz":
            def partly(tmp):
                write(tmp)
                raise OSError(28, "No space left on device", str(path))
            return plain(path, partly)
        return plain(path, write)

    out = tmp_path / "full"
    monkeypatch.setattr(evolve, "atomic_write", full)
    with pytest.raises(OSError, match="No space left"):
        run(out)
    assert not list(out.rglob("*.tmp"))
    monkeypatch.setattr(evolve, "atomic_write", plain)
    run(out, resume=True)
    run(tmp_path / "clean")
    assert (out / "generations.jsonl").read_bytes() == (tmp_path / "clean" / "generations.jsonl").read_bytes()


def test_failed_individual_gets_minus_inf_and_the_run_goes_on(tmp_path):
    def failing(seed, genomes):
        ev = evolve.standin_evaluator(seed, genomes)
        ev.F[0] = np.nan                  # as population PPO reports a member whose state went NaN
        ev.success_rate[0] = np.nan
        ev.failed = np.arange(len(ev.F)) == 0
        return ev

    lines = []
    state = evolve.run(CFG, tmp_path / "f", failing, log=lines.append)
    recs = records(tmp_path / "f")
    failed = [r for r in recs if r["F"] is None]
    assert len(failed) == CFG.generations + 1 and all(r["fitness"] is None for r in failed)
    assert all(r["fitness"] is not None for r in recs if r["F"] is not None)
    assert state.generation == CFG.generations
    best = max(r["fitness"] for r in recs if r["fitness"] is not None)
    assert np.isclose(np.max(state.scores.fitness), best)
    assert sum("fitness -inf (failed" in line for line in lines) == len(failed)


def test_dedupe_reuses_scores(tmp_path):
    calls = []

    def counting(seed, genomes):
        calls.append(len(genomes))
        return evolve.standin_evaluator(seed, genomes)

    cfg = dataclasses.replace(CFG, dedupe=True, generations=4)
    evolve.run(cfg, tmp_path / "d", counting, log=lambda s: None)
    recs = records(tmp_path / "d")
    assert sum(calls) <= len(recs)


def test_real_training_gives_the_same_records_twice(tmp_path):
    """Same seed, config and device: the records of a run with real PPO are
    the same bytes (the second run reuses the compiled trainer)."""
    cfg = evolve.preset("smoke", generations=0)
    for name in ("a", "b"):
        evolve.run(cfg, tmp_path / name, evolve.ppo_evaluator(cfg, log=lambda s: None), log=lambda s: None)
    a, b = ((tmp_path / n / "generations.jsonl").read_bytes() for n in ("a", "b"))
    assert a == b
    assert all(r["F"] is not None for r in records(tmp_path / "a"))
    timings = evolve.read_timings(tmp_path / "a")
    assert [t["generation"] for t in timings] == [0] and timings[0]["train_seconds"] > 0
    t = timings[0]
    assert t["setup_seconds"] > 0 and t["save_seconds"] > 0      # the models compiled, the policies written
    assert t["wall_seconds"] >= t["train_seconds"] + t["setup_seconds"] + t["save_seconds"]


def test_merged_requests_train_with_their_own_keys():
    """ppo_evaluator.many (sweeps) gives each request's members the keys they
    would have alone, wherever the request sits in the merged population."""
    from pathlib import Path

    cfg = evolve.preset("smoke", generations=0)
    ev = evolve.ppo_evaluator(cfg, log=None)
    genomes = Path(__file__).parent.parent / "assets" / "genomes"
    gs = [genome_json.load(genomes / n) for n in ("six_thrusters.json", "paper_fig1.json",
                                                   "symmetric_cross.json", "six_thrusters.json")]
    a = ev.many([(5, gs[:2]), (6, gs[2:])])
    b = ev.many([(6, gs[2:]), (5, gs[:2])])
    np.testing.assert_array_equal(a[0].F, b[1].F)
    np.testing.assert_array_equal(a[1].F, b[0].F)
    assert np.isfinite(a[0].F).all()


def test_retrain_keeps_the_training_of_the_highest_F_and_flies_them_all(tmp_path, capsys):
    """spacemod retrain: the run's final best body, trained again (the smoke
    run's own program size, so its trainer is reused), kept and evaluated."""
    from spacemod_mjx.cli import main

    cfg = evolve.preset("smoke", generations=0)
    run = tmp_path / "run"
    evolve.run(cfg, run, evolve.ppo_evaluator(cfg, log=lambda s: None), log=lambda s: None)
    args = ["retrain", str(run), "--steps", str(cfg.ppo.total_steps), "--trainings", str(cfg.population),
            "--episodes", "4"]
    assert main(args) == 0
    out = run / "retrained"
    doc = json.loads((out / "trainings.json").read_text())
    F = [t["F"] for t in doc["trainings"]]
    assert len(F) == cfg.population and doc["kept"] == int(np.argmax(F))
    assert doc["command"].startswith(f"spacemod retrain {run} --steps {cfg.ppo.total_steps} --trainings")
    assert all(t["eval"]["episodes"] == 4 for t in doc["trainings"])
    best = json.loads((run / "best" / "genome.json").read_text())
    assert json.loads((out / "genome.json").read_text())["modules"] == best["modules"]
    assert json.loads((out / "policy" / "policy.json").read_text())["F"] == pytest.approx(max(F))
    assert (out / "robot.xml").stat().st_size > 0
    assert f"kept training {doc['kept']} of {cfg.population}" in capsys.readouterr().out
    # The kept policy is an ordinary checkpoint.
    assert main(["eval", str(out / "policy"), "--episodes", "2"]) == 0
    # Run again, by default four times as long as the run trained: the
    # output is replaced whole and nothing is left beside it.
    assert main(["retrain", str(run), "--trainings", str(cfg.population), "--episodes", "4", "--seed", "1"]) == 0
    doc = json.loads((out / "trainings.json").read_text())
    assert doc["seed"] == 1 and doc["steps"] == 4 * cfg.ppo.total_steps
    assert sorted(p.name for p in run.iterdir() if p.name.startswith(".retrained")) == []
    capsys.readouterr()
    assert main(["retrain", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert "not a run directory" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "sweep.json").write_text("{}")
    assert main(["retrain", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "a sweep, not a run" in err and len(err.strip().splitlines()) == 1
