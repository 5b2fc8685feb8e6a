"""The forage deployment (hunger -> navigation -> locomotion -> world), shortened: four
processes through the supervisor and one process giving the same traces; its report;
any level killed mid-run resumes from its checkpoint."""
from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

from .conftest import dacs, wait_for

pytestmark = pytest.mark.bus
FORAGE = Path(__file__).resolve().parents[2] / "deploy" / "forage.toml"
LEVELS = ("locomotion", "navigation", "hunger")


def check_forage_outputs(out: Path, ticks: int) -> dict:
    for f in ("report.md", "summary.json", "path_intact.png", "path_severe.png"):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    for lv in LEVELS:
        assert (out / "checkpoints" / f"r0.{lv}.ckpt").is_file(), lv
        rows = (out / "trace" / f"r0.{lv}.csv").read_text().splitlines()
        assert [int(r.split(",")[0]) for r in rows[1:]][-1] == ticks - 1, lv
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["phases"]) == ["intact", "severe"] and summary["navigator"] == "navigation"
    return summary


def test_forage_short_over_bus_equals_in_process(up_factory, tmp_path):
    ticks = 500
    a = tmp_path / "inproc"
    r = dacs("run", FORAGE, "--ticks", ticks, "--out", a, "--quiet", "--seed", 2, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    up = up_factory(FORAGE, "--ticks", ticks, "--seed", 2, name="bus")
    assert up.proc.wait(timeout=300) == 0, up.output()[-3000:]
    check_forage_outputs(a, ticks)
    check_forage_outputs(up.out, ticks)
    assert sorted(p.name for p in (up.out / "logs").iterdir()) == \
        sorted(["world.log"] + [f"r0.{lv}.log" for lv in LEVELS])   # four processes
    for lv in LEVELS:
        f = f"r0.{lv}.csv"
        assert (a / "trace" / f).read_bytes() == (up.out / "trace" / f).read_bytes(), f"trace {f} differs"
    nav = (a / "trace" / "r0.navigation.csv").read_text().splitlines()
    actions = {r.split(",")[4] for r in nav[1:]}
    assert len(actions) > 1  # it does choose among the locomotion commands


def test_forage_levels_killed_mid_run_resume_from_checkpoints(up_factory):
    ticks = 2600
    up = up_factory(FORAGE, "--ticks", ticks, name="killed")
    wait_for(lambda: "ready" in up.output(), 60, what="ready")
    wait_for(lambda: (up.by_name().get("world") or {}).get("ticks", 0) > 1100, 240, what="1100 ticks")
    pid = up.by_name()["r0.navigation"]["pid"]
    os.kill(pid, signal.SIGKILL)
    wait_for(lambda: (up.by_name().get("world") or {}).get("ticks", 0) > 1300
             and (up.by_name().get("r0.navigation") or {}).get("pid") not in (None, pid), 240,
             what="1300 ticks, navigation restarted")
    os.kill(up.by_name()["r0.hunger"]["pid"], signal.SIGKILL)
    assert up.proc.wait(timeout=400) == 0, up.output()[-3000:]
    for lv in ("navigation", "hunger"):
        log = (up.out / "logs" / f"r0.{lv}.log").read_text()
        assert "resumed from" in log and "restart 1" in log, lv
    check_forage_outputs(up.out, ticks)
