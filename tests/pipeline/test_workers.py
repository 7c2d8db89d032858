"""Pool workers die with the pipeline and never hold its lock; ``--workers`` reaches every stage."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from benchkit.cli import app

COND = "eudc:driver"


def _children(pid: int) -> list[int]:
    out = []
    task = Path(f"/proc/{pid}/task")
    for t in task.iterdir() if task.is_dir() else []:
        try:
            out += [int(c) for c in (t / "children").read_text().split()]
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")  # a zombie has exited (in a container nobody may reap it)


@pytest.fixture
def big_raw(paper_campaign, tmp_path):
    root = tmp_path / "raw"
    shutil.copytree(paper_campaign, root / paper_campaign.name)  # 800+ runs: reduce uses its pool
    return root


@pytest.mark.slow  # about 40 s: a pipeline over the 800-run sample campaign, killed, then run again
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs /proc")
def test_sigkill_inside_reduce_kills_the_workers_and_the_next_run_proceeds(big_raw, tmp_path):
    p = tmp_path / "p"
    cmd = [sys.executable, "-m", "benchkit.cli", "pipeline", "--raw", str(big_raw), "--processed", str(p),
           "--conditions", COND, "--workers", "3"]  # this process reads too: 2 worker processes
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.monotonic() + 60
    workers: list[int] = []
    while time.monotonic() < deadline and len(workers) < 2 and proc.poll() is None:
        workers = _children(proc.pid)
        time.sleep(0.05)
    assert len(workers) >= 2, "the reduce step never started its workers"
    assert not (p / "paper-sample" / "reduction.json").exists()  # still inside reduce
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "workers outlived the killed pipeline"
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300, check=False)  # no --wait: lock is free
    assert done.returncode == 0, done.stderr
    assert (p / "paper-sample" / "reduction.json").is_file()


def test_workers_option_reaches_the_reduce_step(big_raw, tmp_path, monkeypatch):
    from benchkit.reduce import reading as campaign  # the module that starts the pool

    def no_pool(*a, **kw):
        raise AssertionError("reduce started a process pool although --workers 1")

    monkeypatch.setattr(campaign, "ProcessPoolExecutor", no_pool)
    r = CliRunner().invoke(app, ["pipeline", "--raw", str(big_raw), "--processed", str(tmp_path / "p"),
                                 "--conditions", COND, "--backend", "inprocess", "--workers", "1", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["reduced"] == ["paper-sample"]


def test_a_changed_run_file_under_a_hidden_name_is_seen(small_master, tmp_path):
    raw = tmp_path / "raw"
    shutil.copytree(small_master, raw / "small")
    src, hidden = "runs/cvt_r1.050_n2000_t160_rep2.csv", "runs/.rep2.csv"
    (raw / "small" / src).rename(raw / "small" / hidden)
    idx = (raw / "small" / "runs.csv").read_text().replace(src, hidden)
    (raw / "small" / "runs.csv").write_text(idx)

    def run():
        r = CliRunner().invoke(app, ["pipeline", "--raw", str(raw), "--processed", str(tmp_path / "p"),
                                     "--conditions", COND, "--backend", "inprocess", "--json"])
        assert r.exit_code == 0, r.output
        return json.loads(r.stdout)

    assert run()["reduced"] == ["small"]
    assert run()["reductions_skipped"] == ["small"]
    f = raw / "small" / hidden
    lines = f.read_text().splitlines()
    cells = lines[150].split(",")
    cells[2] = f"{float(cells[2]) + 5.0:.4f}"  # one input-torque sample 5 N·m higher
    lines[150] = ",".join(cells)
    f.write_text("\n".join(lines) + "\n")
    assert run()["reduced"] == ["small"]  # the file it read changed: not "nothing changed"
