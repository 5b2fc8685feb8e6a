"""The collective deployment, shortened: two robots in one world, each with its own
levels, over the bus through the supervisor and in one process; the same traces, and
each robot's outputs present and consistent."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from .conftest import dacs
from .test_paper import check_outputs

pytestmark = pytest.mark.bus
COLLECTIVE = Path(__file__).resolve().parents[2] / "deploy" / "collective.toml"
TICKS = 800


def test_collective_short_over_bus_equals_in_process(up_factory, tmp_path):
    a = tmp_path / "inproc"
    r = dacs("run", COLLECTIVE, "--ticks", TICKS, "--out", a, "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    up = up_factory(COLLECTIVE, "--ticks", TICKS, name="bus")
    assert up.proc.wait(timeout=300) == 0, up.output()[-3000:]
    for out in (a, up.out):
        top = json.loads((out / "summary.json").read_text())
        assert sorted(top["robots"]) == ["r0", "r1"] and top["ticks"] == TICKS
        for robot, leg in (("r0", 0), ("r1", 3)):
            s = check_outputs(out, robot, out / robot)
            assert s == top["robots"][robot] and s["robot"] == robot
            assert [f["leg"] for f in s["phases"]["crippled"]["faults"] if f["robot"] == robot] == [leg]
        report = (out / "report.md").read_text()
        assert report.count("| r0 | crippled | leg0 h off |") == 4 and report.count("| r1 | crippled | leg3 h off |") == 4
    traces = sorted(p.name for p in (a / "trace").iterdir())
    assert traces == ["r0.gait.csv", "r0.locomotion.csv", "r1.gait.csv", "r1.locomotion.csv"]
    for name in traces:
        assert (a / "trace" / name).read_bytes() == (up.out / "trace" / name).read_bytes(), f"trace {name} differs"
    # each robot learns with its own seed
    assert (a / "trace" / "r0.locomotion.csv").read_bytes() != (a / "trace" / "r1.locomotion.csv").read_bytes()
