"""spacemod report: every figure from a run directory, and one offline page."""

import dataclasses
import re
import types

import jax
import numpy as np
import pytest

from spacemod_mjx import evolve, genome_json, policy_io, ppo, report
from spacemod_mjx.cli import main

from conftest import load_script

CFG = evolve.EvolveConfig(algo="ega", env="feenv", population=6, children=4, generations=4, n_init=6, seed=3)


def _run(out, cfg=CFG):
    evolve.run(cfg, out, evolve.standin_evaluator, log=lambda s: None)
    return report.load(out)


def _not_blank(path):
    import matplotlib.image

    img = matplotlib.image.imread(path)[..., :3]
    return img.std() > 0.05 and len(np.unique((img * 8).astype(int).reshape(-1, 3), axis=0)) > 4


def _fake_policy(run, record, updates=12):
    """An untrained policy with a made-up learning curve, as spacemod evolve saves them."""
    cfg = run.cfg
    params, norm = ppo.init_params(jax.random.PRNGKey(0), ppo.make_networks(cfg.ppo))
    curve = {"mean_return": np.linspace(-50, 20, updates), "fuel_used": np.linspace(0.5, 1.5, updates),
             "success_rate": np.linspace(0, 1, updates)}
    curve["mean_return"][:3] = np.nan     # no episode finished yet
    configs = {"ppo": cfg.ppo, "task": cfg.task, "physics": cfg.physics, "morphology": cfg.morphology,
               "genome": cfg.genome}
    policy_io.save_member(run.path / "policies" / str(record["id"]), genome_json.from_json(record["genome"]),
                          cfg.env, configs, params, norm, 1.0, False, curve)


@pytest.fixture(scope="module")
def reported(tmp_path_factory):
    run = _run(tmp_path_factory.mktemp("report") / "run")
    _fake_policy(run, run.best())
    written = report.report(run, seed=0, log=lambda s: None)
    return run, written


def test_every_figure_is_written_and_not_blank(reported):
    run, written = reported
    names = {p.name for p in written}
    assert names == {"fitness.png", "gallery.png", "trajectories.png", "training_return.png",
                     "training_fuel.png", "family_tree.png", "report.html"}
    for p in written:
        assert p.stat().st_size > 1000
        if p.suffix == ".png":
            assert p.parent == run.path / "plots" and _not_blank(p), p


def test_page_is_self_contained(reported):
    run, _ = reported
    page = (run.path / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 6
    assert not re.search(r"(src|href)=[\"'](https?:|//|[^d\"'][^\"']*\.(png|js|css))", page)
    best = run.best()
    assert f"#{best['id']}" in page and "Top individuals" in page
    # the generation-0 best has no policy here: the page says so instead of failing
    if run.best(0)["id"] != best["id"]:
        assert "No trajectory for the generation 0 best" in page


def test_gallery_and_ancestry_follow_the_records(reported):
    run, _ = reported
    assert report.gallery_generations(run) == [0, 2, 4]
    best = run.best()
    assert best["fitness"] == max(r["fitness"] for r in run.records if r["fitness"] is not None)
    tree = report.ancestry(run, best["id"])
    assert best["id"] in tree
    for r in tree.values():
        assert all(p in tree and tree[p]["generation"] < r["generation"] for p in r["parents"])
    assert any(r["generation"] == 0 for r in tree.values())
    gens, b, m = report.fitness_curves(run)
    assert list(gens) == list(range(5)) and np.all(np.diff(b) >= 0) and np.all(m <= b)


def test_trajectory_starts_where_the_task_starts(reported):
    run, _ = reported
    tr = report.episode(run.policy_dir(run.best()), seed=0)
    d0 = np.linalg.norm(tr.pursuer[0] - tr.evader[0])
    assert abs(d0 - np.linalg.norm(tr.rel[0])) < 1.0          # the same geometry two ways
    assert 40e3 < d0 < 60e3                                   # d_p = 50 km, after one step
    assert np.all(np.linalg.norm(tr.evader, axis=-1) < 1e6)   # relative to the nearby reference point


def test_trajectory_seed_is_the_first_in_which_the_final_best_captures(reported, monkeypatch):
    run, _ = reported
    fly = report.episodes(run.policy_dir(run.best()))
    np.testing.assert_array_equal(fly(0).pursuer, report.episode(run.policy_dir(run.best()), 0).pursuer)
    flown = []

    def fake(seed):
        flown.append(seed)
        return types.SimpleNamespace(success=seed in (5, 7))
    assert report.first_capture(fake, range(3, 9)) == 5 and flown == [3, 4, 5]
    assert report.first_capture(fake, range(3)) is None

    publish = load_script("publish_reproduction")
    env = run.cfg.env
    assert publish.trajectory_seed(run, 4, 0) == (4, f"{env}, episode seed 4")
    monkeypatch.setattr(report, "episodes", lambda policy: fake)
    assert publish.trajectory_seed(run, 4, 3) == (5, f"{env}, episode seed 5 (the first from 4 in which the final "
                                                     "best captures)")
    assert publish.trajectory_seed(run, 0, 3) == (0, f"{env}, episode seed 0 (the final best captures in none of "
                                                     "seeds 0-2)")


def test_frameworks_figure_groups_seeds(tmp_path):
    a = _run(tmp_path / "a")
    b = _run(tmp_path / "b", dataclasses.replace(CFG, seed=4))
    c = _run(tmp_path / "c", dataclasses.replace(CFG, algo="random"))
    out = tmp_path / "frameworks.png"
    report.plot_frameworks([a, b, c], out)
    assert _not_blank(out)


def test_cli_report_errors_are_one_line(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "not a run directory" in err and len(err.strip().splitlines()) == 1
    run = _run(tmp_path / "r")
    assert main(["report", str(run.path), str(run.path), "--labels", "x"]) == 2
    assert "2 runs" in capsys.readouterr().err
    assert main(["report", str(run.path), "--no-trajectories"]) == 0
    assert "figures in" in capsys.readouterr().out
    assert (run.path / "report.html").exists()


def test_saved_tracks_round_trip_and_draw_one_row_per_env(reported, tmp_path):
    run, _ = reported
    tracks = report.load_tracks(run.path / "plots" / "trajectories.npz")
    assert [label for label, _ in tracks][-1].startswith("final best #")
    label, tr = tracks[-1]
    assert tr.pursuer.shape == tr.evader.shape == (len(tr.time), 3) and isinstance(tr.success, bool)
    report.plot_trajectories([("feenv", tracks), ("meenv", tracks[-1:])], tmp_path / "t.png")
    import matplotlib.image

    assert matplotlib.image.imread(tmp_path / "t.png").shape[0] > 1000 and _not_blank(tmp_path / "t.png")
