"""``dacs top`` on a real paper run: its frames show the services, their ticks per
second, the levels' learning figures, and a killed level's restart."""
from __future__ import annotations

import os
import signal
from pathlib import Path

import msgpack
import pytest

from dacs_bus import keys
from deploy.security import open_client

from .conftest import Up, dacs, pid_alive, wait_for

pytestmark = pytest.mark.bus
PAPER = Path(__file__).resolve().parents[2] / "deploy" / "paper.toml"
SERVICES = ("r0.gait", "r0.locomotion", "world")
COMMANDS = ("forward", "backward", "left", "right")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A paper run long enough for every test here (stopped at the end)."""
    up = Up(PAPER, tmp_path_factory.mktemp("top") / "out", "--ticks", 20000, "--seed", 1)
    try:
        wait_for(lambda: "ready" in up.output(), 60, what="supervisor ready")
        yield up
    finally:
        if up.proc.poll() is None:
            up.stop(signal.SIGINT, timeout=15)
        if up.proc.poll() is None:
            os.killpg(up.proc.pid, signal.SIGKILL)
            up.proc.wait()


def frames(text: str) -> list[str]:
    parts = text.split("dacs top · ")
    return ["dacs top · " + p for p in parts[1:]]


def service_rows(frame: str) -> dict[str, list[str]]:
    """The services table's rows by name: NAME ROBOT PID STATE TICKS TICKS/S RESTARTS LAST-EXIT REJECTS UPTIME."""
    rows = {}
    for line in frame[:frame.index("\nlevels")].splitlines():
        tok = line.split()
        if len(tok) == 10 and tok[0] in SERVICES:
            rows[tok[0]] = tok
    return rows


def query(endpoint: str, service: str) -> dict:
    """A health reply, or the supervisor's status (``service="supervisor"``), in this process."""
    with open_client(endpoint) as s:
        for rep in s.get(keys.health(service), timeout=3.0):
            if rep.ok:
                return msgpack.unpackb(rep.ok.payload.to_bytes(), raw=False)
    return {}


def world_tick(up: Up) -> int:
    return query(up.endpoint, "world").get("ticks") or 0


def test_top_frames_show_services_rates_and_learning(run):
    # the locomotion level's first performed step is at tick 243 (seed 1; dacs run --ticks 1200)
    wait_for(lambda: world_tick(run) >= 300, 90, what="tick 300")
    r = dacs("top", "--frames", 2, "--interval", 1, "--connect", run.endpoint, timeout=60)
    assert r.returncode == 0, r.stderr
    fs = frames(r.stdout)
    assert len(fs) == 2, r.stdout
    for f in fs:
        assert "paper" in f.splitlines()[0] and "phase intact" in f.splitlines()[0]
        rows = service_rows(f)
        assert set(rows) == set(SERVICES), f
        for name, tok in rows.items():
            assert tok[3] == "running" and int(tok[2]) > 0, tok
            assert float(tok[5]) >= 0, f"{name}: ticks/s {tok[5]}"  # every frame's rate: since the last look
            assert tok[6:9] == ["0", "-", "0"], tok  # no restart, no exit, no reject
        # the levels: their current commands and own figures; the locomotion ABM's cost per gait
        levels = f[f.index("\nlevels"):f.index("learning: cost per step")]
        lv = {line.split()[0]: line.split() for line in levels.splitlines()
              if line.split()[:1] in (["r0.gait"], ["r0.locomotion"])}
        assert lv["r0.locomotion"][2] in COMMANDS and "work" in lv["r0.locomotion"], lv
        assert lv["r0.gait"][2] in COMMANDS and "dx" in lv["r0.gait"], lv
        learning = f[f.index("learning: cost per step"):]
        costs = {line.split()[1]: line.split()[2:] for line in learning.splitlines()
                 if line.split()[:1] == ["r0.locomotion"]}
        assert set(costs) == set(COMMANDS), learning
        assert any(c[0] != "-" and float(c[0]) > 0 for c in costs.values()), learning
    # the run stepped meanwhile: every service's rate above zero (in one frame at least: a
    # loaded machine may stall the lockstep for a moment)
    assert any(all(float(tok[5]) > 0 for tok in service_rows(f).values()) for f in fs), fs
    tick = lambda f: int(f.splitlines()[0].split("tick ")[1].split("/")[0])  # noqa: E731
    assert tick(fs[1]) > tick(fs[0])


def test_top_shows_the_restart_of_a_killed_level(run):
    def locomotion() -> dict:
        return {x["name"]: x for x in query(run.endpoint, "supervisor")["services"]}["r0.locomotion"]

    before = locomotion()
    assert before["state"] == "running" and before["restarts"] == 0
    os.kill(before["pid"], signal.SIGKILL)
    new = wait_for(lambda: (lambda x: x if x["state"] == "running" and x["pid"] != before["pid"] else None)(
        locomotion()), 30, what="r0.locomotion restarted and alive")
    assert pid_alive(new["pid"]) and not pid_alive(before["pid"])
    r = dacs("top", "--once", "--interval", 0.5, "--connect", run.endpoint, timeout=60)
    assert r.returncode == 0, r.stderr
    rows = service_rows(frames(r.stdout)[0])
    loco = rows["r0.locomotion"]
    assert loco[2] == str(new["pid"]) and loco[3] == "running" and loco[6:8] == ["1", str(-signal.SIGKILL)], rows
    assert rows["r0.gait"][6:8] == ["0", "-"] and rows["world"][6:8] == ["0", "-"], rows


def test_top_without_a_router_says_so(capsys):
    from deploy.cli import main
    from deploy.run.netutil import free_port

    with pytest.raises(SystemExit) as e:
        main(["top", "--once", "--connect", f"tcp/127.0.0.1:{free_port()}"])
    assert "no Zenoh router reachable" in str(e.value), e.value
