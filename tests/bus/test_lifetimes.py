"""No process outlives its run: a level stops on SIGTERM or SIGINT with its router,
peers and folder gone; a supervisor's services follow it when it is SIGKILLed; and the
suite's own leftover check (tests/conftest.py) fails a run that leaks a process."""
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

from dacs_bus.config import BusConfig
from deploy import security

from .conftest import HERE, pid_alive, wait_for

pytestmark = pytest.mark.bus
ROOT = HERE.parents[1]
LOCKSTEP = HERE / "deployments" / "lockstep.toml"


def _stray_level(up, tmp_path: Path, name: str) -> tuple[subprocess.Popen, Path]:
    """A level process on the run's bus, started by this test (so no PR_SET_PDEATHSIG ties
    it to the supervisor): r0.top's credential, a robot the access list gives it nothing
    of, so it joins and waits for a sense that never comes."""
    cred = security.load_credential(up.out / security.SECURITY_DIR / "services" / "r0.top.json")
    out_dir = tmp_path / name
    level = {"robot": "r9", "level": "top", "plugin": "commander", "params": {"command": 0}, "seed": 0,
             "below": "ctl", "out_dir": str(out_dir)}
    spec = {"kind": "level", "name": "r9.top", "level": level, "log_level": "INFO", "credential": str(cred.file),
            "bus": security.secure_bus(BusConfig(connect=[up.endpoint]), cred, None).to_dict()}
    log = tmp_path / f"{name}.log"
    p = subprocess.Popen([sys.executable, "-m", "deploy.run.launch", json.dumps(spec)], cwd=ROOT,
                         stdout=open(log, "w"), stderr=subprocess.STDOUT)
    return p, log


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_level_stops_with_router_peers_and_folder_gone(up_factory, tmp_path, sig):
    up = up_factory(LOCKSTEP, "--ticks", "10000000")
    wait_for(lambda: "ready" in up.output(), 60, what="ready")
    level, log = _stray_level(up, tmp_path, "stray")
    try:
        wait_for(lambda: level.poll() is not None or "joined the bus" in log.read_text(), 30, what="the stray level on the bus")
        assert level.poll() is None, log.read_text()
        os.killpg(up.proc.pid, signal.SIGKILL)  # router and peers gone at once
        up.proc.wait()
        shutil.rmtree(tmp_path / "stray", ignore_errors=True)  # and its folder
        level.send_signal(sig)
        t = time.monotonic()
        level.wait(timeout=10)
        took = time.monotonic() - t
        assert took < 5.0, (took, log.read_text()[-2000:])
    finally:
        if level.poll() is None:
            level.kill()
            level.wait()


def test_services_follow_a_killed_supervisor(up_factory):
    up = up_factory(LOCKSTEP, "--ticks", "10000000")
    wait_for(lambda: "ready" in up.output(), 60, what="ready")
    pids = [s["pid"] for s in up.ps()]
    assert len(pids) == 3, pids
    os.kill(up.proc.pid, signal.SIGKILL)  # the supervisor only
    up.proc.wait()
    wait_for(lambda: not any(pid_alive(p) for p in pids), 10, what="every service gone")


def test_the_suites_leftover_check_fails_a_leak(tmp_path):
    """The check of tests/conftest.py, run on a test that leaves an orphan behind (a
    double fork: its parent exits, so only the subreaper finds it)."""
    (tmp_path / "test_leak.py").write_text(
        "import subprocess\n"
        "def test_leaks():\n"
        "    subprocess.run(['sh', '-c', 'sleep 120 >/dev/null 2>&1 &'], check=True)\n")
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "tests.conftest", "-p", "no:cacheprovider",
                        "--rootdir", str(tmp_path), "-c", os.devnull, str(tmp_path / "test_leak.py")],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode != 0, r.stdout
    assert "outlived" in r.stdout and "sleep 120" in r.stdout, r.stdout
    assert "1 passed" in r.stdout, r.stdout  # the test itself passed: the check failed the run
