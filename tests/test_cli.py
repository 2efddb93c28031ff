"""The ``spacemod`` command: output, exit codes, and one-line errors."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spacemod_mjx import benchmarks, genome_json
from spacemod_mjx.cli import main

from conftest import GENOMES, load_script


def test_validate_prints_summary(capsys):
    assert main(["validate", str(GENOMES / "paper_fig1.json")]) == 0
    out = capsys.readouterr().out
    assert "valid genome, 11 modules" in out
    assert "control 1, auxiliary 2, energy 3, propulsion 3, connector 2" in out
    assert "110 kg" in out and "-X 50 N" in out and "+X 0 N" in out
    assert "f_s 0.000" in out and "f_m 18" in out


def test_validate_json(capsys):
    assert main(["validate", str(GENOMES / "symmetric_cross.json"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["f_s"] == 1.0 and info["thrust_N"]["+X"] == 50.0 and info["modules"] == 11


def test_config_flags_reach_the_rules(capsys):
    assert main(["validate", str(GENOMES / "paper_fig1.json"), "--genome.max-modules", "8"]) == 2
    err = capsys.readouterr().err
    assert err.strip().endswith("11 modules exceeds max_modules = 8 [rule 8]")


@pytest.mark.parametrize("content,needle", [
    ("{", "not valid JSON"),
    ("", "file is empty"),
    ('{"format": "spacemod-genome/1", "modules": [{"type": "control"}, {"type": "energy", "parent": 0, "face": "+x"}]}',
     "at least one auxiliary module is required [rule 2]"),
])
def test_invalid_file_one_line_exit_2(tmp_path, capsys, content, needle):
    f = tmp_path / "bad.json"
    f.write_text(content)
    assert main(["validate", str(f)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("spacemod: error: ")
    assert cap.out == ""


def test_bad_config_value_is_one_line(capsys):
    assert main(["validate", str(GENOMES / "paper_fig1.json"), "--morphology.module-edge", "-1"]) == 2
    assert "module_edge must be positive" in capsys.readouterr().err


def test_config_from_json_restores_tuples_and_names_bad_options():
    from spacemod_mjx.config import EvolveConfig, PPOConfig, from_dict, json_object
    cfg = from_dict(PPOConfig, {"hidden_sizes": [128, 128], "num_envs": 64})
    assert cfg.hidden_sizes == (128, 128) and hash(cfg) == hash(PPOConfig(num_envs=64, hidden_sizes=(128, 128)))
    saved = json.loads(json.dumps(dataclasses.asdict(EvolveConfig())))
    assert from_dict(EvolveConfig, saved) == EvolveConfig()
    assert from_dict(EvolveConfig, {**saved, "gone": 1}, strict=False) == EvolveConfig()
    for bad, needle in (({"hidden_size": [8]}, "PPOConfig has no option 'hidden_size'"),
                        ({"learning_rate": "fast"}, "PPOConfig.learning_rate must be a number, got 'fast'"),
                        ({"num_envs": 0}, "num_envs must be a positive integer")):
        with pytest.raises(ValueError, match=needle):
            from_dict(PPOConfig, bad)
    with pytest.raises(Exception, match="must be a JSON object"):
        json_object("[1]")


def test_script_config_overrides_fail_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, "scripts/train_ppo.py", str(GENOMES / "six_thrusters.json"),
                        "--out", str(tmp_path / "run"), "--ppo", '{"hidden_size": [8]}'],
                       capture_output=True, text=True, cwd=Path(__file__).parents[1])
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines()[-1].startswith(
        "train_ppo.py: error: PPOConfig has no option 'hidden_size' (options: total_steps, num_envs,")
    assert not (tmp_path / "run").exists()
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "spacemod-genome/1", "modules": []}')
    r = subprocess.run([sys.executable, "scripts/eval_reference.py", "--genomes", str(bad)],
                       capture_output=True, text=True, cwd=Path(__file__).parents[1])
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines()[-1] == (
        f"eval_reference.py: error: {bad}: {genome_json.FORMAT}: 'modules' must be a non-empty list")
    r = subprocess.run([sys.executable, "scripts/episode_anatomy.py", str(bad)],
                       capture_output=True, text=True, cwd=Path(__file__).parents[1])
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines()[-1] == (
        f"episode_anatomy.py: error: {bad}: {genome_json.FORMAT}: 'modules' must be a non-empty list")
    r = subprocess.run([sys.executable, "scripts/episode_anatomy.py", str(tmp_path), "--env", "feenv"],
                       capture_output=True, text=True, cwd=Path(__file__).parents[1])
    assert r.returncode == 2 and r.stderr.strip().splitlines()[-1].endswith(
        "--env and --task are for a genome file; a checkpoint flies with the env and task it was trained on")


def test_episode_anatomy_splits_the_return_into_its_terms():
    """The per-group return terms of scripts/episode_anatomy.py add up to the
    return over each episode's own steps, and the end miss is read after its
    last step: two episodes of 4 steps, one captured in its second step."""
    anatomy = load_script("episode_anatomy")
    rows = lambda a, b: np.array([a, b], np.float64)
    r = {"alive": rows([1, 1, 0, 0], [1, 1, 1, 1]), "success": rows([0, 1, 0, 0], [0, 0, 0, 0]),
         "reward": rows([1, 110, 99, 99], [-1, -2, -3, -4]), "bonus": rows([0, 100, 50, 50], [0, 0, 0, 0]),
         "thrust_cost": rows([0.5, 0.25, 9, 9], [1, 1, 1, 1]),
         "miss": rows([3e4, 2e4, 7, 7], [4e4, 5e4, 6e4, 7e4]), "miss_after": rows([2e4, 300, 7, 7], [5e4, 6e4, 7e4, 1.5e5]),
         "fuel": rows([0.1, 0.2, 0, 0], [0.1, 0.2, 0.3, 0.4]), "time_to_go": rows([3e3] * 4, [3e3] * 4),
         "distance": rows([5e4] * 4, [5e4] * 4), "demand": rows([1] * 4, [1] * 4)}
    out = anatomy.anatomy(r, d_work=1_000.0)
    assert out["success_rate"] == 0.5 and out["mean_return"] == pytest.approx((111 - 10) / 2)
    won, lost = out["captured"], out["not_captured"]
    assert (won["mean_return"], won["mean_return_success_and_boundary"], won["mean_return_thrust"]) == \
        pytest.approx((111, 100, -0.75))
    assert won["mean_return_shaping"] == pytest.approx(11.75)
    assert (won["predicted_miss_at_start_m"], won["predicted_miss_at_end_m"]) == (3e4, 300)
    assert (lost["mean_return"], lost["mean_return_thrust"], lost["mean_return_shaping"]) == pytest.approx((-10, -4, -6))
    assert lost["predicted_miss_at_end_m"] == 1.5e5


def test_benchmark_scripts_physics_settings():
    phys = benchmarks.physics_config(["substep_unroll=5", "coast_rotation_dt=none", "rotation_dt=0.5",
                                      "gravity=false"])
    assert (phys.substep_unroll, phys.coast_rotation_dt, phys.rotation_dt, phys.gravity) == (5, None, 0.5, False)
    for item, says in (("bogus=1", "has no option 'bogus'"), ("rotation_dt", "FIELD=VALUE"),
                       ("substep_unroll=five", "substep_unroll must be a number, got 'five'"),
                       ("gravity=garbage", "gravity must be true or false"), ("rotation_dt=-1", "--set: ")):
        with pytest.raises(SystemExit, match=says):
            benchmarks.physics_config([item])


def test_console_script_exit_codes_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "spacemod-genome/1", "modules": [{"type": "robot"}]}')
    ok = subprocess.run([sys.executable, "-m", "spacemod_mjx.cli", "validate", str(GENOMES / "paper_fig1.json")],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    # python -m spacemod_mjx is the same command.
    r = subprocess.run([sys.executable, "-m", "spacemod_mjx", "validate", str(bad)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "unknown module type 'robot'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_imports_print_nothing_to_stdout():
    # Without the optional warp backend, MJX prints two notices on import,
    # and brax.envs imports MJX: whichever module reaches it first decides
    # whether the JSON of `spacemod eval --json` still parses.
    mods = ["spacemod_mjx.ppo", "spacemod_mjx.envs.pursuit", "spacemod_mjx.policy_io", "spacemod_mjx.baseline"]
    for m in mods:
        r = subprocess.run([sys.executable, "-c", f"import {m}"], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert r.stdout == "", (m, r.stdout)


def test_export_writes_loadable_mjcf(tmp_path, capsys):
    import mujoco
    out = tmp_path / "robot.xml"
    assert main(["export", str(GENOMES / "paper_fig1.json"), "-o", str(out)]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    names = {m.geom(i).name for i in range(m.ngeom)}
    assert "module_6_propulsion" in names and m.nu == 3 + 3
    assert main(["export", str(GENOMES / "paper_fig1.json"), "-o", str(tmp_path / "no" / "x.xml")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_export_meshes_and_picture(tmp_path, capsys):
    import matplotlib.image
    import numpy as np
    import trimesh

    from spacemod_mjx import genome_json as J
    g = J.load(GENOMES / "paper_fig1.json")
    n_modules, n_thrusters = int(np.sum(g.live)), int(np.sum(np.asarray(g.live) & (np.asarray(g.types) == 3)))
    glb, stl, png = tmp_path / "robot.glb", tmp_path / "robot.stl", tmp_path / "robot.png"
    assert main(["export", str(GENOMES / "paper_fig1.json"), "-o", str(tmp_path / "robot.xml"),
                 "--glb", str(glb), "--stl", str(stl), "--png", str(png)]) == 0
    scene = trimesh.load(glb)
    boxes = {k: v for k, v in scene.geometry.items() if k.startswith("module_")}
    assert len(boxes) == n_modules and sum(k.startswith("nozzle_") for k in scene.geometry) == n_thrusters
    assert "module_6_propulsion" in boxes
    for box in boxes.values():   # a 0.3 m cube: 8 corners, 12 triangles
        assert len(box.vertices) == 8 and len(box.faces) == 12
        assert np.allclose(box.extents, 0.3, atol=1e-6)
    solid = trimesh.load(stl)
    assert np.allclose(solid.bounds, scene.bounds, atol=1e-4)
    img = matplotlib.image.imread(png)
    colours = {tuple(c) for c in np.round(img[..., :3].reshape(-1, 3) * 8).astype(int)}
    assert img.shape[0] >= 400 and len(colours) > 10           # not blank: shaded modules and a legend
    assert main(["export", str(GENOMES / "paper_fig1.json"), "--png", str(tmp_path / "no" / "x.png")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_simulate_writes_eci_trajectory(tmp_path, capsys):
    import numpy as np
    out = tmp_path / "traj.npz"
    args = ["simulate", str(GENOMES / "symmetric_cross.json"), "--env", "meenv", "--policy", "random",
            "--steps", "3", "--seed", "4", "--out", str(out)]
    assert main(args) == 0
    assert "wrote" in capsys.readouterr().out
    d = np.load(out)
    assert d["t"].tolist() == [0.0, 100.0, 200.0, 300.0]
    for k in ("r_p", "v_p", "r_e", "v_e", "w_p"):
        assert d[k].shape == (4, 3) and d[k].dtype == np.float64
    assert d["q_p"].shape == (4, 4) and d["fuel_used"].shape == (4,)
    # ECI: the evader starts on the circular orbit of radius R, 50 km from the pursuer.
    assert np.linalg.norm(d["r_e"][0]) == pytest.approx(6_971_393.0, abs=1.0)
    assert np.linalg.norm(d["v_e"][0]) == pytest.approx(np.sqrt(3.986004418e14 / 6_971_393.0), rel=1e-6)
    assert np.linalg.norm(d["r_p"][0] - d["r_e"][0]) == pytest.approx(50_000.0, abs=0.05)
    assert (np.diff(d["fuel_used"]) >= 0).all() and d["fuel_used"][-1] > 0
    # Same seed, same file.
    again = tmp_path / "again.npz"
    assert main(args[:-1] + [str(again)]) == 0
    assert all(np.array_equal(d[k], np.load(again)[k]) for k in d)


@pytest.mark.parametrize("extra,needle", [
    (["--steps", "0"], "--steps must be at least 1"),
    (["--policy", "smart"], "expected zero, random or an existing policy directory"),
    (["--env", "space"], "--env"),
    (["--physics.burn-time", "500"], "burn_time must be in (0, control_interval)"),
])
def test_simulate_rejects_bad_flags(capsys, extra, needle):
    assert main(["simulate", str(GENOMES / "paper_fig1.json")] + extra) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1


def test_evolve_rejects_bad_runs_before_any_work(tmp_path, capsys):
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("data")
    assert main(["evolve", "--out", str(full)]) == 2
    assert "already exists and is not empty" in capsys.readouterr().err
    assert main(["evolve", "--resume", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err
    (tmp_path / "config.json").write_text('{"format": "spacemod-run/0"}')
    assert main(["evolve", "--resume", str(tmp_path)]) == 2
    assert "made by another version" in capsys.readouterr().err
    (tmp_path / "config.json").write_text("{")
    assert main(["evolve", "--resume", str(tmp_path)]) == 2
    assert "corrupted" in capsys.readouterr().err
    for flags, needle in [(["--preset", "huge"], "--preset 'huge'"), (["--algo", "pso"], "pso"),
                          (["--population", "2"], "at least the tournament group"),
                          (["--ppo.total-steps", "-5"], "total_steps must be a positive integer"),
                          (["--ppo.total-steps", "5", "--ppo.total_steps", "6"], "--ppo.total-steps is given twice"),
                          (["--out", str(full / "x" / "run")], "cannot create it"),
                          (["--resume", str(full), "--population", "8"], "drop --population")]:
        assert main(["evolve", *flags]) == 2
        err = capsys.readouterr().err
        assert needle in err and len(err.strip().splitlines()) == 1, (flags, err)
    assert (full / "x").read_text() == "data"       # nothing was touched


def test_evolve_flags_override_the_preset():
    from spacemod_mjx import cli, evolve
    cmd = cli.parse(["evolve", "--preset", "quick", "--generations", "9", "--ppo.total-steps", "4096"])
    assert cmd.config == evolve.preset("quick", generations=9,
                                       ppo=dataclasses.replace(evolve.preset("quick").ppo, total_steps=4096))
    assert cmd.out == Path("runs/quick")
    assert cli.parse(["evolve"]).config == evolve.preset("smoke")


def test_bench_rejects_bad_flags_before_any_work(tmp_path, capsys):
    # The suite itself runs in CI (`spacemod bench --quick`); it is minutes, not a test.
    assert main(["bench", "--out", str(tmp_path / "missing" / "bench.json")]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and len(err.strip().splitlines()) == 1
    assert main(["bench", "--parts", "physics", "speed"]) == 2
    assert "speed" in capsys.readouterr().err
    assert main(["bench", "--env", "xenv"]) == 2
    err = capsys.readouterr().err
    assert "xenv" in err and len(err.strip().splitlines()) == 1


def test_render_writes_a_video_of_the_episode(tmp_path, capsys):
    from spacemod_mjx import render
    out = tmp_path / "rollout.mp4"
    assert main(["render", str(GENOMES / "six_thrusters.json"), "--out", str(out)]) == 0
    assert "captured" in capsys.readouterr().out
    video = render.read_mp4(out)
    assert video.shape[0] >= 30 and video.shape[1:] == (480, 640, 3)
    first = video[0].astype(float)
    assert first.std() > 5 and len(np.unique(first.reshape(-1, 3) // 32, axis=0)) > 5   # not blank
    assert not np.array_equal(video[0], video[-1])
    assert main(["render", str(tmp_path), "--out", str(tmp_path / "x.mp4")]) == 2
    assert "not a run directory" in capsys.readouterr().err


@pytest.mark.parametrize("error,code,needle", [(OSError(28, "No space left on device", "/x/gen_0003.npz"), 1,
                                                "/x/gen_0003.npz: No space left on device"),
                                               (KeyboardInterrupt(), 130, "interrupted")])
def test_failures_during_a_run_are_one_line_with_the_way_to_resume(tmp_path, capsys, monkeypatch, error, code,
                                                                    needle):
    from spacemod_mjx import evolve

    def failing(*a, **k):
        raise error
    monkeypatch.setattr(evolve, "run", failing)
    out = tmp_path / "run"
    assert main(["evolve", "--out", str(out)]) == code
    err = capsys.readouterr().err
    assert needle in err and f"spacemod evolve --resume {out}" in err and len(err.strip().splitlines()) == 1


def test_commands_but_bench_keep_compiled_programs_on_disk(tmp_path, monkeypatch, capsys):
    from spacemod_mjx import compile_cache

    calls = []
    monkeypatch.setattr(compile_cache, "enable", lambda path=None: calls.append(path))
    assert main(["validate", str(GENOMES / "paper_fig1.json")]) == 0
    assert calls == [None]
    assert main(["bench", "--out", str(tmp_path / "missing" / "bench.json")]) == 2
    assert calls == [None], "bench reports compile times, so it must compile afresh"
    capsys.readouterr()

    # Where: our variable's folder, else the user's cache folder; or nowhere.
    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR", raising=False)
    monkeypatch.delenv(compile_cache.ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert compile_cache.default_dir() == tmp_path / "xdg" / "spacemod_mjx" / "xla"
    monkeypatch.setenv(compile_cache.ENV, str(tmp_path / "own"))
    assert compile_cache.default_dir() == tmp_path / "own"
    for off in ("off", "0"):
        monkeypatch.setenv(compile_cache.ENV, off)
        assert compile_cache.turned_off() and compile_cache.default_dir() is None


@pytest.mark.parametrize("setting", ["folder", "off"])
def test_compile_cache_writes_where_told(tmp_path, setting):
    # A fresh process: JAX reads the cache folder once, at its first compile.
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env["SPACEMOD_COMPILE_CACHE"] = str(tmp_path / "xla") if setting == "folder" else "off"
    script = ("import jax, jax.numpy as jnp\n"
              "from spacemod_mjx import compile_cache\n"
              "print(compile_cache.enable())\n"
              "jax.jit(lambda x: jnp.sin(x) * 3.0)(jnp.ones(5)).block_until_ready()\n")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    if setting == "folder":
        assert r.stdout.strip() == str(tmp_path / "xla")
        assert any((tmp_path / "xla").iterdir())
    else:
        assert r.stdout.strip() == "None" and not (tmp_path / "xla").exists()
