"""``dacs view --save`` on a real paper run writes a Rerun recording that the Rerun
SDK reads back: the robot's poses as the world sent them, its feet, and the
locomotion ABM's learning curves. Skipped without the ``viewer`` extra."""
from __future__ import annotations

import math
import os
import signal
import subprocess
import threading
from collections import Counter
from pathlib import Path

import pytest

from dacs_bus import keys
from dacs_bus.codec import Sense, decode
from deploy.security import open_client

from .conftest import DACS, Up, wait_for

pytestmark = pytest.mark.bus
rr_chunk = pytest.importorskip("rerun.chunk", reason="dacs view needs the viewer extra (rerun-sdk)")
PAPER = Path(__file__).resolve().parents[2] / "deploy" / "paper.toml"


def read_rrd(path: Path) -> tuple[Counter, dict[int, list[float]], set]:
    """Rows per entity, the body's translation per tick, the cost curves' commands."""
    rows: Counter = Counter()
    poses: dict[int, list[float]] = {}
    for c in rr_chunk.RrdReader(path).stream():
        rows[c.entity_path] += c.num_rows
        if c.entity_path == "/world/r0":
            b = c.to_record_batch()
            for t, tr in zip(b.column("tick").to_pylist(), b.column("Transform3D:translation").to_pylist()):
                poses[t] = tr[0]
    curves = {e.rsplit("/", 1)[1] for e in rows if e.startswith("/curves/r0/locomotion/cost/")}
    return rows, poses, curves


def _client(endpoint: str):
    try:
        return open_client(endpoint, timeout=1.0)
    except Exception:  # not listening yet, or its credential not written yet
        return None


def test_view_saves_a_recording_of_a_live_run(tmp_path):
    up = Up(PAPER, tmp_path / "out", "--ticks", 20000, "--seed", 1)
    seen: dict[int, list[float]] = {}
    lock = threading.Lock()

    def on_sense(smp):  # what the world sent, to compare with what the view logged
        m = decode(smp.payload.to_bytes(), Sense)
        with lock:
            seen[m.tick] = m.readings["pose"][:3]

    view = None
    rrd = tmp_path / "run.rrd"
    try:
        # the view may start as soon as the router is up, while the services start
        with wait_for(lambda: _client(up.endpoint), 60, what="the supervisor's router") as s:
            sub = s.declare_subscriber(keys.sense("r0"), on_sense)
            view = subprocess.Popen(DACS + ["view", "--save", str(rrd), "--connect", up.endpoint],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            assert "logging" in view.stdout.readline()  # subscribed
            with lock:
                n0 = len(seen)
            wait_for(lambda: len(seen) >= n0 + 300, 60, what="300 ticks while the view logs")
            view.send_signal(signal.SIGINT)  # Ctrl-C: it writes what it has and exits
            out, err = view.communicate(timeout=60)
            sub.undeclare()
        assert view.returncode == 0, err
        assert up.proc.poll() is None  # the run went on meanwhile
    finally:
        if view is not None and view.poll() is None:
            view.kill()
            view.wait()
        if up.proc.poll() is None:
            up.stop(signal.SIGINT, timeout=15)
        if up.proc.poll() is None:
            os.killpg(up.proc.pid, signal.SIGKILL)
            up.proc.wait()
    assert "0 rejected, 0 dropped" in out, out
    rows, poses, curves = read_rrd(rrd)
    assert rows["/world/r0/body"] == 1  # static
    assert len(poses) >= 100 and rows["/world/r0/feet"] == 1 + rows["/world/r0"] >= 1 + len(poses), rows  # + static
    assert rows["/world/paths/r0"] > 0
    # the poses are the world's, tick by tick (float32 in the recording)
    common = sorted(set(poses) & set(seen))
    assert len(common) >= 100, (len(poses), len(seen))
    for t in common:
        assert all(math.isclose(a, b, abs_tol=1e-6) for a, b in zip(poses[t], seen[t])), (t, poses[t], seen[t])
    assert all(0.0 < poses[t][2] < 0.2 for t in common)  # the body stands
    assert max(poses) - min(poses) + 1 >= 250  # of the 300 ticks the test waited (subscribing takes a moment)
    # learning curves: the locomotion ABM's costs per gait, named as its commands
    assert curves and curves <= {"forward", "backward", "left", "right"}, rows
