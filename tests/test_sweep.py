"""Sweeps: several evolutions in lockstep, their inner loops merged."""

import dataclasses
import json
import shutil

import numpy as np
import pytest

from spacemod_mjx import evolve, report, retrain, sweep
from spacemod_mjx.cli import main

from conftest import load_script

BASE = evolve.EvolveConfig(algo="ega", env="feenv", population=8, children=4, generations=2, n_init=6)
ALGOS, SEEDS = ("ega", "random"), (1, 2)


class Merging:
    """A standin evaluator that also takes several requests at once, and counts the calls."""

    def __init__(self, crash_after=None):
        self.calls, self.envs, self.crash_after = [], [], crash_after

    def __call__(self, seed, genomes):
        return evolve.standin_evaluator(seed, genomes)

    def many(self, requests, envs=None):
        if self.crash_after is not None and len(self.calls) == self.crash_after:
            raise RuntimeError("killed")
        self.calls.append([len(gs) for _, gs in requests])
        self.envs.append(envs)
        return [evolve.standin_evaluator(seed, gs) for seed, gs in requests]


def quiet(_):
    pass


def test_sweep_runs_are_the_runs_alone_with_one_inner_loop_call_per_generation(tmp_path):
    ev = Merging()
    states = sweep.run(BASE, ALGOS, SEEDS, tmp_path / "s", ev, log=quiet)
    # Generation 0 trains every run's population at once, then every run's children.
    assert ev.calls == [[8] * 4] + [[4] * 4] * BASE.generations
    for algo in ALGOS:
        for seed in SEEDS:
            name = sweep.run_name(algo, seed)
            alone = tmp_path / f"alone-{name}"
            evolve.run(dataclasses.replace(BASE, algo=algo, seed=seed), alone, evolve.standin_evaluator, log=quiet)
            assert (tmp_path / "s" / name / "generations.jsonl").read_bytes() == \
                (alone / "generations.jsonl").read_bytes()
            assert states[name].generation == BASE.generations
    assert json.loads((tmp_path / "s" / "sweep.json").read_text())["seeds"] == list(SEEDS)


def test_killed_sweep_resumes_to_the_same_records(tmp_path):
    whole = tmp_path / "whole"
    sweep.run(BASE, ALGOS, SEEDS, whole, Merging(), log=quiet)
    cut = tmp_path / "cut"
    with pytest.raises(RuntimeError):
        sweep.run(BASE, ALGOS, SEEDS, cut, Merging(crash_after=2), log=quiet)
    base, algos, seeds = sweep.load(cut)
    sweep.run(base, algos, seeds, cut, Merging(), resume=True, log=quiet)
    for name in sweep.plan(BASE, ALGOS, SEEDS):
        assert (cut / name / "generations.jsonl").read_bytes() == (whole / name / "generations.jsonl").read_bytes()
    # Resuming a finished sweep trains nothing.
    ev = Merging()
    sweep.run(base, algos, seeds, cut, ev, resume=True, log=quiet)
    assert ev.calls == []


def test_a_finished_sweep_is_extended_on_resume(tmp_path):
    longer = dataclasses.replace(BASE, generations=BASE.generations + 1)
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    sweep.run(longer, ALGOS, SEEDS, whole, Merging(), log=quiet)
    sweep.run(BASE, ALGOS, SEEDS, cut, Merging(), log=quiet)
    ev = Merging()
    sweep.run(longer, ALGOS, SEEDS, cut, ev, resume=True, log=quiet)
    assert ev.calls == [[BASE.children] * 4]
    for name in sweep.plan(BASE, ALGOS, SEEDS):
        assert (cut / name / "generations.jsonl").read_bytes() == (whole / name / "generations.jsonl").read_bytes()
        assert evolve.load_config(cut / name) == dataclasses.replace(longer, algo=name.split("-")[0],
                                                                      seed=int(name[-1]))
    assert sweep.load(cut)[0] == longer
    # Cut back past where the runs are: refused, and sweep.json is left as it was.
    with pytest.raises(evolve.RunError, match="has run 3 generations already"):
        sweep.run(BASE, ALGOS, SEEDS, cut, Merging(), resume=True, log=quiet)
    assert sweep.load(cut)[0] == longer


def test_resume_on_the_command_line_takes_generations(tmp_path, monkeypatch):
    monkeypatch.setattr(evolve, "ppo_evaluator", lambda cfg, log=print: Merging())
    out = tmp_path / "s"
    assert main(["sweep", "--out", str(out), "--algos", "ega", "--seeds", "0", "--generations", "1",
                 "--episodes", "0"]) == 0
    assert main(["sweep", "--resume", str(out), "--generations", "2", "--episodes", "0"]) == 0
    assert main(["sweep", "--resume", str(out), "--episodes", "0"]) == 0      # no flag keeps the saved count
    assert sweep.load(out)[0].generations == 2
    assert len(evolve.read_records(out / "ega-seed0")) == 4 + 2 * 4
    assert main(["evolve", "--resume", str(out / "ega-seed0"), "--generations", "3"]) == 0
    assert evolve.load_config(out / "ega-seed0").generations == 3
    assert len(evolve.read_records(out / "ega-seed0")) == 4 + 3 * 4


def test_summary_and_figures(tmp_path):
    out = tmp_path / "s"
    states = sweep.run(BASE, ALGOS, SEEDS, out, Merging(), log=quiet)
    summary = sweep.summarize(out, states, BASE, ALGOS, SEEDS, episodes=0)
    for algo in ALGOS:
        entry = summary["feenv"][algo]
        best = [evolve.best_and_mean(states[sweep.run_name(algo, s)].scores.fitness)[0] for s in SEEDS]
        assert entry["final_best_fitness"] == pytest.approx(best)
        assert all(m <= b for m, b in zip(entry["final_mean_fitness"], entry["final_best_fitness"]))
    results = tmp_path / "results.json"
    results.write_text(json.dumps({"meenv": {"ega": {"final_best_fitness": [1.0]}}}))
    sweep.write_summary(out, summary, results)
    merged = json.loads(results.read_text())
    assert set(merged) == {"meenv", "feenv"} and merged["feenv"] == json.loads((out / "summary.json").read_text())["feenv"]
    for path in sweep.plot(out, BASE, ALGOS, SEEDS):
        assert path.stat().st_size > 10_000
    text = sweep.write_comparison(out, BASE, ALGOS, SEEDS, summary).read_text()
    rows = {line.split(" | ")[0][2:]: line for line in text.splitlines() if line.startswith("| E") or
            line.startswith("| R")}
    assert set(rows) == {"EGA", "Random+PPO"} and "169.0 → 318.0" in rows["EGA"]
    # Each seed's final population: the share of bodies with no propulsion module, from its genomes.
    for algo, name in (("ega", "EGA"), ("random", "Random+PPO")):
        shares = []
        for seed in SEEDS:
            state = states[sweep.run_name(algo, seed)]
            genomes = {r["id"]: r["genome"] for r in state.records}
            shares.append(np.mean([not any(m["type"] == "propulsion" for m in genomes[int(i)]["modules"])
                                   for i in state.ids]))
        assert rows[name].split(" | ")[5] == ", ".join(f"{x:.0%}" for x in shares)
    means = {a: sum(summary["feenv"][a]["final_best_fitness"]) / len(SEEDS) for a in ALGOS}
    for algo, name in (("ega", "EGA"), ("random", "Random+PPO")):
        assert f"{name} ({means[algo]:.1f})" in text
    verdict = "the paper's order." if means["ega"] > means["random"] else "not the paper's order"
    assert verdict in text and "on cpu" in text.lower()
    # With an evaluation of the best body (episodes=0 skipped it), its row says how it did and how the misses ended.
    evaluated = {**summary, "feenv": {**summary["feenv"], "ega": {
        **summary["feenv"]["ega"], "best_success_rate": 0.75, "best_fuel_used": 1.9, "eval_episodes": 256,
        "best_run": "ega-seed1", "best_id": 3,
        "best_ended": {"captured": 0.75, "out_of_bounds": 0.01, "tank_empty": 0.24, "time_limit": 0.0}}}}
    row = [line for line in sweep.comparison(out, BASE, ALGOS, SEEDS, evaluated).splitlines()
           if line.startswith("| EGA")][0]
    assert "success 0.75, fuel 1.90 kg; 24% ended with an empty tank (256 episodes; ega-seed1, id 3)" in row


GROUP_ALSO = {"meenv": ("ega",)}


def test_a_group_trains_both_environments_in_one_call_per_generation(tmp_path):
    ev = Merging()
    parts = sweep.group(BASE, ALGOS, SEEDS, GROUP_ALSO, tmp_path / "g")
    states = sweep.run_group(parts, tmp_path / "g", ev, log=quiet)
    # One call per generation for the six runs of both environments, each request with its own.
    assert ev.calls == [[8] * 6] + [[4] * 6] * BASE.generations
    assert all(envs == ["feenv"] * 4 + ["meenv"] * 2 for envs in ev.envs)
    assert sweep.is_group(tmp_path / "g") and not sweep.is_group(tmp_path / "g" / "feenv")
    for part, got in zip(parts, states):
        # Each part is an ordinary sweep: the same records as the sweep alone.
        alone = tmp_path / f"alone-{part.base.env}"
        sweep.run(part.base, part.algos, part.seeds, alone, Merging(), log=quiet)
        assert sweep.load(part.out) == sweep.load(alone)
        for name in sweep.plan(part.base, part.algos, part.seeds):
            assert (part.out / name / "generations.jsonl").read_bytes() == (alone / name / "generations.jsonl").read_bytes()
            assert evolve.load_config(part.out / name).env == part.base.env
            assert got[name].generation == BASE.generations
    assert [(p.base, p.algos, p.seeds, p.out) for p in sweep.load_group(tmp_path / "g")] == \
        [(p.base, p.algos, p.seeds, p.out) for p in parts]


def test_a_killed_group_resumes_and_extends_on_the_command_line(tmp_path, monkeypatch, capsys):
    out = tmp_path / "g"
    flags = ["--algos", "ega", "--seeds", "1", "--generations", "1", "--population", "6", "--children", "2",
             "--n-init", "6", "--episodes", "0"]
    crashing = Merging(crash_after=1)
    monkeypatch.setattr(evolve, "ppo_evaluator", lambda cfg, log=print: crashing)
    with pytest.raises(RuntimeError):
        main(["sweep", "--out", str(out), "--env", "meenv", "--also", "feenv:ega,random", *flags])
    ev = Merging()
    monkeypatch.setattr(evolve, "ppo_evaluator", lambda cfg, log=print: ev)
    assert main(["sweep", "--resume", str(out), "--generations", "2", "--episodes", "0"]) == 0
    assert ev.calls == [[2] * 3] * 2 and ev.envs[0] == ["meenv", "feenv", "feenv"]
    printed = capsys.readouterr().out
    assert "meenv ega: final best fitness" in printed and "feenv random: final best fitness" in printed
    parts = sweep.load_group(out)
    assert [(p.base.env, p.algos, p.base.generations) for p in parts] == [("meenv", ("ega",), 2),
                                                                          ("feenv", ("ega", "random"), 2)]
    for part in parts:
        assert sweep.load(part.out)[0] == part.base
        assert (part.out / "summary.json").is_file() and (part.out / "comparison.md").is_file()
        for name in sweep.plan(part.base, part.algos, part.seeds):
            assert len(evolve.read_records(part.out / name)) == 6 + 2 * 2
    assert main(["sweep", "--resume", str(out), "--episodes", "0"]) == 0        # finished: nothing to train
    assert len(ev.calls) == 2
    packed = tmp_path / "packed"
    assert main(["pack", str(out), str(packed)]) == 0
    assert sweep.is_group(packed) and (packed / "feenv" / "random-seed1" / "generations.jsonl").is_file()
    assert main(["sweep", "--resume", str(packed), "--generations", "3", "--episodes", "0"]) == 0
    assert len(ev.calls) == 3 and [p.base.generations for p in sweep.load_group(packed)] == [3, 3]


def test_a_time_limit_stops_a_group_between_generations_and_resume_goes_on(tmp_path, monkeypatch, capsys):
    import time

    class Slow(Merging):
        def many(self, requests, envs=None):
            time.sleep(0.2)
            return super().many(requests, envs)

    flags = ["--algos", "ega", "--seeds", "1", "--generations", "2", "--population", "6", "--children", "2",
             "--n-init", "6", "--episodes", "0"]
    ev = Slow()
    monkeypatch.setattr(evolve, "ppo_evaluator", lambda cfg, log=print: ev)
    out = tmp_path / "g"
    # Generation 0 always runs; generation 1 would end after 0.3 s, so it does not start.
    assert main(["sweep", "--out", str(out), "--env", "meenv", "--also", "feenv:ega", "--time-limit", "0.3",
                 *flags]) == 75
    err = capsys.readouterr().err
    assert f"continue with: spacemod sweep --resume {out}" in err and len(err.strip().splitlines()) == 1
    assert len(ev.calls) == 1 and not (out / "meenv" / "summary.json").exists()
    assert main(["sweep", "--resume", str(out), "--time-limit", "1e6", "--episodes", "0"]) == 0
    assert len(ev.calls) == 3
    clean = tmp_path / "clean"
    assert main(["sweep", "--out", str(clean), "--env", "meenv", "--also", "feenv:ega", *flags]) == 0
    for env in ("meenv", "feenv"):
        assert (out / env / "ega-seed1" / "generations.jsonl").read_bytes() == \
            (clean / env / "ega-seed1" / "generations.jsonl").read_bytes()


def test_a_group_killed_while_it_was_being_made_resumes_to_the_same_records(tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    sweep.run_group(sweep.group(BASE, ALGOS, SEEDS, GROUP_ALSO, whole), whole, Merging(), log=quiet)
    with pytest.raises(RuntimeError):
        sweep.run_group(sweep.group(BASE, ALGOS, SEEDS, GROUP_ALSO, cut), cut, Merging(crash_after=0), log=quiet)
    # Killed while writing the second part's sweep.json, and (as if) while the
    # first part's last run was writing its config.json: each holds only the
    # temporary of its atomic write.
    for unbegun, name in [(cut / "meenv", "sweep.json"), (cut / "feenv" / sweep.run_name("random", 2), "config.json")]:
        shutil.rmtree(unbegun)
        unbegun.mkdir()
        (unbegun / f".{name}.k1ll3d.tmp").write_text("{")
    ev = Merging()
    sweep.run_group(sweep.load_group(cut), cut, ev, resume=True, log=quiet)
    assert ev.calls == [[8] * 6] + [[4] * 6] * BASE.generations
    assert not [*cut.rglob(".*.k1ll3d.tmp")]     # what the kill left is cleared when the part is made
    for part in sweep.load_group(whole):
        assert sweep.load(cut / part.base.env) == sweep.load(part.out)
        for name in sweep.plan(part.base, part.algos, part.seeds):
            assert (cut / part.base.env / name / "generations.jsonl").read_bytes() == \
                (part.out / name / "generations.jsonl").read_bytes()


@pytest.mark.parametrize("args, message", [
    (["--also", "feenv"], "expected ENV:ALGO"),
    (["--also", "mars:ega"], "expected ENV:ALGO"),
    (["--also", "feenv:ega", "--env", "feenv"], "the sweep's own environment"),
    (["--also", "meenv:ega", "meenv:ga"], "given twice"),
    (["--also", "meenv:ega,ega"], "given twice"),
    (["--also", "meenv:nope"], "nope"),
    (["--algos", "ega", "ega"], "given twice"),
    (["--seeds", "0", "--seeds", "1"], "--seeds is given twice"),
    (["--also", "meenv:ega", "--also=meenv:ga"], "--also is given twice"),
    (["--seed", "3"], "--seed: a sweep takes --seeds"),
    (["--algos", "nope"], "nope"),
    (["--resume", "X", "--population", "3"], "drop --population"),
    (["--time-limit", "0"], "--time-limit must be a positive number of seconds"),
    (["--time-limit", "60", "--cluster.num-processes", "2", "--cluster.coordinator", "localhost:1234"],
     "--time-limit is for one process"),
])
def test_bad_sweep_flags_are_one_line_errors(tmp_path, capsys, args, message):
    args = [a.replace("X", str(tmp_path)) for a in args]
    assert main(["sweep", "--out", str(tmp_path / "o"), *args] if "--resume" not in args else ["sweep", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_resume_of_something_else_is_a_one_line_error(tmp_path, capsys):
    (tmp_path / "sweep.json").write_text(json.dumps({"format": "spacemod-sweep/0"}))
    assert main(["sweep", "--resume", str(tmp_path)]) == 2
    assert "another version" in capsys.readouterr().err
    assert main(["sweep", "--resume", str(tmp_path / "none")]) == 2
    assert "not a sweep directory" in capsys.readouterr().err


def test_a_packed_sweep_resumes_and_reports_as_the_original(tmp_path, capsys):
    from spacemod_mjx import report

    longer = dataclasses.replace(BASE, generations=BASE.generations + 1)
    whole, cut, packed = tmp_path / "whole", tmp_path / "cut", tmp_path / "copies" / "packed"
    sweep.run(longer, ALGOS, SEEDS, whole, Merging(), log=quiet)
    sweep.run(BASE, ALGOS, SEEDS, cut, Merging(), log=quiet)
    wanted = {}
    for name in sweep.plan(BASE, ALGOS, SEEDS):     # the standin trains nothing: stand-in policies
        for r in evolve.read_records(cut / name):
            (cut / name / "policies" / str(r["id"])).mkdir(parents=True, exist_ok=True)
            (cut / name / "policies" / str(r["id"]) / "policy.json").write_text(str(r["id"]))
        run = report.load(cut / name)
        wanted[name] = {str(r["id"]) for r in [run.best(0), run.best(), *report.top_records(run, report.CURVES)]}
    assert main(["pack", str(cut), str(packed)]) == 0
    assert "policies kept" in capsys.readouterr().out
    for name in sweep.plan(BASE, ALGOS, SEEDS):
        assert {p.name for p in (packed / name / "policies").iterdir()} == wanted[name]
        assert len(wanted[name]) < len(evolve.read_records(cut / name))
        same = [p.relative_to(cut) for p in (cut / name).rglob("*") if p.is_file() and "policies" not in p.parts]
        assert same and all((packed / p).read_bytes() == (cut / p).read_bytes() for p in same)
    assert (packed / "sweep.json").read_bytes() == (cut / "sweep.json").read_bytes()
    one = next(iter(wanted))                        # a run alone packs the same way
    assert main(["pack", str(cut / one), str(tmp_path / "one")]) == 0
    assert {p.name for p in (tmp_path / "one" / "policies").iterdir()} == wanted[one]
    sweep.run(longer, ALGOS, SEEDS, packed, Merging(), resume=True, log=quiet)
    for name in sweep.plan(BASE, ALGOS, SEEDS):
        assert (packed / name / "generations.jsonl").read_bytes() == (whole / name / "generations.jsonl").read_bytes()
    # Into a folder that holds something, or from one that is no run: one line, nothing written.
    for args, message in (([str(cut), str(packed)], "not an empty directory"),
                          ([str(tmp_path), str(tmp_path / "p2")], "neither a run"),
                          ([str(cut), str(cut / "inner")], "is inside")):
        assert main(["pack", *args]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "p2").exists() and not (cut / "inner").exists()
    assert [p.name for p in (tmp_path / "copies").iterdir()] == ["packed"]


def _finished_group(out):
    """A finished group of one EGA run on FEEnv and one on MEEnv, with its outputs (as spacemod sweep writes them)."""
    parts = sweep.group(BASE, ("ega",), (1,), {"meenv": ("ega",)}, out)
    for part, states in zip(parts, sweep.run_group(parts, out, Merging(), log=quiet)):
        summary = sweep.summarize(part.out, states, part.base, part.algos, part.seeds, episodes=0)
        sweep.write_summary(part.out, summary)
        sweep.plot(part.out, part.base, part.algos, part.seeds)
        sweep.write_comparison(part.out, part.base, part.algos, part.seeds, summary)


def test_publish_reproduction_merges_finished_sweeps(tmp_path, capsys):
    publish = load_script("publish_reproduction")
    group = tmp_path / "group"
    _finished_group(group)
    fe, me = group / "feenv", group / "meenv"
    out = tmp_path / "results"
    assert publish.main([str(fe), str(me), "--out", str(out)]) == 0
    merged = json.loads((out / "summary.json").read_text())
    # The group directory stands for its sweeps.
    assert publish.main([str(group), "--out", str(tmp_path / "again"), "--capturing", "3"]) == 0
    assert json.loads((tmp_path / "again" / "summary.json").read_text()) == merged
    # The command written beside the tables is the one that made them.
    assert f"publish_reproduction.py {group} --out {tmp_path / 'again'} --capturing 3`" in \
        (tmp_path / "again" / "comparison.md").read_text()
    assert set(merged) == {"feenv", "meenv"} and merged["meenv"] == json.loads((me / "summary.json").read_text())["meenv"]
    for name in ("fitness_feenv.png", "fitness_meenv.png", "gallery_feenv.png", "gallery_meenv.png", "comparison.md"):
        assert (out / name).stat().st_size > 1000, name
    # Standin runs train no policy, so there are no episodes to draw.
    assert not (out / "trajectories.png").exists()
    for env in ("feenv", "meenv"):    # the one run of each is its best
        body = out / "best" / f"{env}_ega-seed1"
        assert (body / "genome.json").read_bytes() == (group / env / "ega-seed1" / "best" / "genome.json").read_bytes()
        assert (body / "robot.xml").is_file() and not (out / "best" / f"{env}_ega-seed1.tmp").exists()
    # A run retrained (spacemod retrain) is published with its retraining.
    retrained = me / "ega-seed1" / "retrained"
    retrained.mkdir()
    evals = [{"success_rate": 0.5, "mean_fuel_used": 0.25}, {"success_rate": 1.0, "mean_fuel_used": 0.5}]
    (retrained / "trainings.json").write_text(json.dumps({
        "command": "spacemod retrain X", "steps": 100, "episodes": 4, "episode_seed": 7, "kept": 1,
        "trainings": [{"F": 1.0, "eval": evals[0]}, {"F": 2.0, "eval": evals[1]}]}))
    assert publish.main([str(group), "--out", str(tmp_path / "retrained")]) == 0
    entry = json.loads((tmp_path / "retrained" / "summary.json").read_text())["meenv"]["ega"]["retrained"]
    assert entry["kept_success_rate"] == 1.0 and entry["success_rate_mean"] == 0.75 and entry["trainings"] == 2
    assert (tmp_path / "retrained" / "best" / "meenv_ega-seed1" / "retrained" / "trainings.json").is_file()
    assert "retrained 2 x 100 steps: the kept policy 1.00" in (tmp_path / "retrained" / "comparison.md").read_text()
    (retrained / "trainings.json").write_text("{}")
    assert publish.main([str(me), "--out", str(tmp_path / "retrained")]) == 2
    assert "trainings.json: unusable" in capsys.readouterr().err
    shutil.rmtree(retrained)
    capsys.readouterr()
    assert publish.main([str(fe), str(fe), "--out", str(out)]) == 2
    assert "a second sweep on feenv" in capsys.readouterr().err
    shutil.rmtree(fe / "ega-seed1" / "best")
    assert publish.main([str(fe), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no best body" in err and len(err.strip().splitlines()) == 1
    (me / "summary.json").unlink()
    assert publish.main([str(me), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "has not finished" in err and len(err.strip().splitlines()) == 1


def test_retrain_best_finds_each_runs_final_best_and_rescores_it(tmp_path, capsys):
    script = load_script("retrain_best")
    group = tmp_path / "group"
    _finished_group(group)
    runs = script.run_dirs([group])
    assert runs == [group / "feenv" / "ega-seed1", group / "meenv" / "ega-seed1"]
    assert script.run_dirs([group / "meenv", runs[0]]) == [runs[1], runs[0]]
    bests = [retrain.best_of(report.load(r)) for r in runs]
    for b, r in zip(bests, runs):
        summary = json.loads((r.parent / "summary.json").read_text())[b.run.cfg.env]["ega"]
        assert b.record["fitness"] == pytest.approx(summary["final_best_fitness"][0])
        assert b.record["id"] == summary["best_id"] and b.name == f"{b.run.cfg.env}/ega-seed1"
        # The record's own training is one of its design's, and its F gives back its MA.
        assert b.record["F"] in b.design_F
        assert script.rescored(b, [b.record["F"], b.record["F"] + 1.0]) == pytest.approx(
            [b.record["fitness"], b.record["fitness"] + b.run.cfg.fitness.w_reward], rel=1e-5)
    assert set(retrain.shared_configs(bests)) == set(retrain.SHARED)
    other = dataclasses.replace(bests[1].run, cfg=dataclasses.replace(
        bests[1].run.cfg, ppo=dataclasses.replace(bests[1].run.cfg.ppo, num_envs=8)))
    with pytest.raises(evolve.RunError, match="ppo config differs"):
        retrain.shared_configs([bests[0], dataclasses.replace(bests[1], run=other)])
    # Two algorithms of two seeds: per seed the mean over its trainings; over seeds their mean and its s.e.
    runs = {}
    for algo, seed, F, ok in (("ega", 0, [1.0, 3.0], True), ("ega", 1, [5.0, 7.0], True),
                              ("ga", 0, [10.0, 10.0], True), ("ga", 1, [float("nan"), 0.0], False)):
        b = dataclasses.replace(bests[1], run=dataclasses.replace(bests[1].run, cfg=dataclasses.replace(
            bests[1].run.cfg, algo=algo, seed=seed)))
        reports = [{"success_rate": 0.5}, {"success_rate": 1.0} if ok else None]
        runs[f"{algo}-{seed}"] = script.run_entry(b, np.array(F), np.array([0.5, 0.5]), reports)
    table = script.frameworks(runs)["meenv"]
    offset = bests[1].record["fitness"] - bests[1].record["F"]
    assert table["ega"]["retrained_best"] == pytest.approx([offset + 2.0, offset + 6.0], rel=1e-5)
    assert table["ega"]["retrained_best_se"] == pytest.approx(np.sqrt(2.0 / 2 + 2.0 / 2) / 2, rel=1e-5)
    # The failed training counts in neither the mean nor the success.
    assert table["ga"]["retrained_best"] == pytest.approx([offset + 10.0, offset + 0.0], rel=1e-5)
    assert table["ga"]["eval_success_mean"] == pytest.approx((0.75 + 0.5) / 2)
    assert table["order_by_retrained_best_mean"] == ["ga", "ega"]
    assert table["order_by_recorded_best_mean"] in (["ega", "ga"], ["ga", "ega"])
    doc = {"command": "c", "device": "cpu", "trainings": 2, "train_wall_s": 1.0, "episodes": 2,
           "episode_seed": 0, "frameworks": {"meenv": table}, "runs": runs}
    text = script.markdown(doc)
    assert "| ega-1 |" in text and "as retrained: ga > ega." in text
    json.dumps(runs, allow_nan=False)    # failed draws are null, not NaN
    assert script.main([str(tmp_path / "nothing"), "--out", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err
    assert "not a run directory" in err and len(err.strip().splitlines()) == 1
    assert script.main([str(group), "--ppo", '{"bogus": 1}', "--out", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err
    assert "--ppo" in err and "bogus" in err and len(err.strip().splitlines()) == 1
