"""One evolution over several processes (jax.distributed), on the CPU: two
processes of one device each give the same records as one process whose
two devices share the population."""

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from spacemod_mjx.cli import main

FLAGS = ["evolve", "--preset", "smoke", "--generations", "0"]


def _spacemod(args, log, devices=1):
    """The command line in a process of its own, its output into the file
    ``log``: with pipes read one process after the other, a process whose
    unread output filled its pipe would stall, and with it its peers."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1",
           "XLA_FLAGS": f"--xla_force_host_platform_device_count={devices}"}
    code = "import sys; from spacemod_mjx.cli import main; sys.exit(main(sys.argv[1:]))"
    with open(log, "w") as f:
        return subprocess.Popen([sys.executable, "-c", code, *args], env=env, stdout=f, stderr=subprocess.STDOUT)


def _finish(procs, logs) -> list[str]:
    """Wait for every process; their output, or a failure showing its tail."""
    try:
        for p in procs:
            p.wait(timeout=600)
    finally:
        for p in procs:     # a peer left waiting for one that failed
            if p.poll() is None:
                p.kill()
    text = [Path(log).read_text() for log in logs]
    assert [p.returncode for p in procs] == [0] * len(procs), "\n".join(t[-1500:] for t in text)
    return text


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes_match_two_devices_of_one(tmp_path):
    out = tmp_path / "cluster"
    cluster = ["--cluster.coordinator", f"127.0.0.1:{_free_port()}", "--cluster.num-processes", "2"]
    names = [tmp_path / f"{n}.log" for n in ("process0", "process1", "alone")]
    procs = [_spacemod([*FLAGS, "--out", str(out), *cluster, "--cluster.process-id", str(i)], names[i]) for i in (0, 1)]
    alone = _spacemod([*FLAGS, "--out", str(tmp_path / "alone")], names[2], devices=2)
    logs = _finish([*procs, alone], names)
    assert (out / "generations.jsonl").read_bytes() == (tmp_path / "alone" / "generations.jsonl").read_bytes()
    assert "generation 0/0" in logs[0] and "generation 0/0" not in logs[1]     # process 0 alone reports
    assert (out / "best" / "policy" / "policy.json").is_file()

    # A sweep of that one run over the same two processes: the same programs
    # (read from the session's cache), the same records, and only process 0
    # reports and writes the summary.
    swept = tmp_path / "sweep"
    cluster[1] = f"127.0.0.1:{_free_port()}"
    names = [tmp_path / f"sweep{i}.log" for i in (0, 1)]
    procs = [_spacemod(["sweep", *FLAGS[1:], "--algos", "ega", "--seeds", "0", "--episodes", "0", "--out", str(swept),
                        *cluster, "--cluster.process-id", str(i)], names[i]) for i in (0, 1)]
    logs = _finish(procs, names)
    assert (swept / "ega-seed0" / "generations.jsonl").read_bytes() == (out / "generations.jsonl").read_bytes()
    assert "summary.json" in logs[0] and "sweep of" not in logs[1] and "summary" not in logs[1]
    assert (swept / "summary.json").is_file()


@pytest.mark.parametrize("flags,needle", [
    (["--cluster.num-processes", "2"], "need a coordinator"),
    (["--cluster.num-processes", "2", "--cluster.coordinator", "host0"], "host:port"),
    (["--cluster.num-processes", "2", "--cluster.coordinator", "h:1", "--cluster.process-id", "2"], "0..1"),
])
def test_bad_cluster_flags_are_one_line(capsys, flags, needle):
    assert main(["evolve", *flags]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1
