"""The collective foraging level over the bus: ``dacs up`` (every level and the collective
its own process) gives the same traces as ``dacs run`` (one process), the take-over of a
crippled robot's patch included; a robot whose process is killed hands its patch to the
other robot until it is back."""
from __future__ import annotations

import csv
import os
import signal
from pathlib import Path

import pytest

from services.collective.targets import item_command

from .conftest import dacs, wait_for

pytestmark = pytest.mark.bus
FILE = Path(__file__).resolve().parents[2] / "deploy" / "collective_forage.toml"
TICKS = 120  # 60 intact, then r0 crippled


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def impatient(tmp_path: Path) -> Path:
    """The shipped deployment with a crippled robot's patch handed over at once."""
    text = FILE.read_text()
    assert text.count("params = { patches = [[0, 1], [2, 3]] }") == 1
    f = tmp_path / "collective_forage.toml"
    f.write_text(text.replace("params = { patches = [[0, 1], [2, 3]] }",
                              "params = { patches = [[0, 1], [2, 3]], patience_ticks = 0 }"))
    return f


def test_collective_short_over_bus_equals_in_process(up_factory, tmp_path):
    a, file = tmp_path / "inproc", impatient(tmp_path)
    r = dacs("run", file, "--ticks", TICKS, "--out", a, "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    up = up_factory(file, "--ticks", TICKS, name="bus")
    assert up.proc.wait(timeout=300) == 0, up.output()[-3000:]
    traces = sorted(p.name for p in (a / "trace").iterdir())
    assert traces == ["_collective.forage.csv"] + [f"r{i}.{lv}.csv" for i in (0, 1)
                                                   for lv in ("hunger", "locomotion", "navigation")]
    for name in traces:
        assert (a / "trace" / name).read_bytes() == (up.out / "trace" / name).read_bytes(), f"trace {name} differs"
    team = rows(a / "trace" / "_collective.forage.csv")
    assert len(team) == TICKS
    # spread: r0 the west patch, r1 the east one; crippled, r0's patch goes to r1 (the
    # faults reading comes with the sense after the phase's first tick)
    assert {r["holders"] for r in team if r["phase"] == "0"} == {"0 1"}
    crippled = [(r["holders"], r["r0.able"]) for r in team if r["phase"] == "1"]
    assert crippled[0] == ("0 1", "1") and set(crippled[1:]) == {("1 1", "0")}
    # each drive got its robot's command, one tick later than the collective chose it
    for robot, first in (("r0", 0), ("r1", 3)):
        hunger = rows(a / "trace" / f"{robot}.hunger.csv")
        assert int(team[0][f"{robot}.target"]) == first
        assert [int(h["command"]) for h in hunger[1:]] == [
            item_command(int(t[f"{robot}.target"]) if t[f"{robot}.target"] != "-1" else None) for t in team[:-1]]


@pytest.mark.slow
def test_killing_a_robots_process_hands_its_patch_to_the_other(up_factory):
    up = up_factory(FILE, "--ticks", 1200, name="killed")
    wait_for(lambda: "ready" in up.output(), 90, what="ready")
    ticks = lambda: (up.by_name().get("world") or {}).get("ticks") or 0  # noqa: E731
    wait_for(lambda: ticks() > 60, 120, what="60 ticks")
    pid = up.by_name()["r1.locomotion"]["pid"]
    os.kill(pid, signal.SIGKILL)
    wait_for(lambda: (up.by_name().get("r1.locomotion") or {}).get("pid") not in (None, pid), 120,
             what="r1.locomotion restarted")
    assert up.proc.wait(timeout=400) == 0, up.output()[-3000:]
    team = rows(up.out / "trace" / "_collective.forage.csv")
    intact = [r for r in team if r["phase"] == "0"]
    down = [i for i, r in enumerate(intact) if r["r1.able"] == "0"]
    assert down, "r1 was never seen gone"
    assert all(intact[i]["holders"] == "0 0" for i in down)  # r0 took over r1's patch
    assert all(intact[i]["r0.target"] in ("0", "1", "2", "3") for i in down)
    after = intact[down[-1] + 1:]
    # back, r1 gets one of them again: the one nearest to it (it stood still meanwhile)
    assert after and all(r["r1.able"] == "1" for r in after)
    assert len({r["holders"] for r in after}) == 1 and after[0]["holders"] in ("0 1", "1 0")
    log = (up.out / "logs" / "collective.forage.log").read_text()
    assert "dacs/r1/locomotion/alive gone" in log
