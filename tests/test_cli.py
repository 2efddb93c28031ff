"""The ``spacemod`` command: output, exit codes, and one-line errors."""

import json
import subprocess
import sys

import pytest

from spacemod_mjx.cli import main

from conftest import GENOMES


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


def test_console_script_exit_codes_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "spacemod-genome/1", "modules": [{"type": "robot"}]}')
    ok = subprocess.run([sys.executable, "-m", "spacemod_mjx.cli", "validate", str(GENOMES / "paper_fig1.json")],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    r = subprocess.run([sys.executable, "-m", "spacemod_mjx.cli", "validate", str(bad)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "unknown module type 'robot'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
