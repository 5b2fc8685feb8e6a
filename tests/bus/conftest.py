"""Helpers for bus-level tests: real processes on a real Zenoh bus (loopback)."""
from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from deploy.run.netutil import free_port

HERE = Path(__file__).parent
DACS = [sys.executable, "-m", "deploy.cli"]


def _die_with_parent() -> None:
    """The supervisor gets SIGTERM if the test process dies (a killed test run
    leaves nothing behind: the supervisor stops its services in turn)."""
    ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)


def dacs(*args, timeout=60, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(DACS + [str(a) for a in args], capture_output=True, text=True, timeout=timeout, **kw)


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is not alive
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except FileNotFoundError:
        return False


def wait_for(pred, timeout=30.0, every=0.1, what="condition", fail=True):
    """Wait by condition: ``pred()``'s first true value, checked every ``every`` s up
    to ``timeout`` s (then an AssertionError naming ``what``, or None with ``fail=False``).
    Tests wait this way, never with a fixed sleep."""
    deadline = time.monotonic() + timeout
    while True:
        v = pred()
        if v:
            return v
        if time.monotonic() >= deadline:
            if fail:
                raise AssertionError(f"timed out after {timeout}s waiting for {what}")
            return None
        time.sleep(every)


class Up:
    """A ``dacs up`` supervisor running in the background on a free port."""

    def __init__(self, file: Path, out: Path, *extra):
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.out = out
        self.log = open(out.parent / f"{out.name}.supervisor.log", "w")
        self.proc = subprocess.Popen(DACS + ["up", str(file), "--out", str(out), "--port", str(self.port),
                                             "--quiet", *map(str, extra)],
                                     stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True,
                                     preexec_fn=_die_with_parent)

    def ps(self) -> list[dict]:
        r = dacs("ps", "--json", "--connect", self.endpoint)
        if r.returncode != 0 and "nothing listens" in r.stderr and self.proc.poll() is None:
            return []  # still starting: the router opens once the run's credentials are made
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout.strip().splitlines()[-1])

    def by_name(self) -> dict[str, dict]:
        return {s["name"]: s for s in self.ps()}

    def output(self) -> str:
        self.log.flush()
        return (self.out.parent / f"{self.out.name}.supervisor.log").read_text()

    def stop(self, sig=signal.SIGINT, timeout=10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout=timeout)
        finally:
            self.log.close()


@pytest.fixture
def up_factory(tmp_path):
    started = []

    def make(file, *extra, name="out"):
        u = Up(Path(file), tmp_path / name, *extra)
        started.append(u)
        return u

    yield make
    for u in started:
        if u.proc.poll() is None:
            os.killpg(u.proc.pid, signal.SIGKILL)
            u.proc.wait()
