"""``dacs top``'s model (deploy/tools/top.py): rates, the steady criterion, the levels'
figures, the join of tokens, health and the supervisor's status, and the drawing."""
from __future__ import annotations

import pytest

from deploy.tools.top import (STEADY_WINDOW, CostTrack, LevelTrack, Sample, TickRate, TopModel, parse_progress, render,
                        service_of)


def test_parse_progress():
    assert parse_progress("fwd 6.0 back 6.1 left - right 1.8") == [("fwd", 6.0), ("back", 6.1), ("left", None),
                                                                  ("right", 1.8)]
    assert parse_progress("seek_ 20.5") == [("seek_", 20.5)]
    assert parse_progress("") == []
    assert parse_progress("fwd nan") == [("fwd", None)]


def test_tick_rate_between_samples_and_none_across_a_restart():
    r = TickRate()
    assert r.update(10.0, 100, pid=1) is None  # a first look
    assert r.update(12.0, 500, pid=1) == pytest.approx(200.0)
    assert r.update(13.0, 40, pid=2) is None  # restarted: a new counter
    assert r.update(14.0, 190, pid=2) == pytest.approx(150.0)
    assert r.update(15.0, 100, pid=2) is None  # a counter that went back
    assert r.update(16.0, None, pid=2) is None


def test_steady_needs_a_full_window_within_ten_percent():
    t = CostTrack()
    for i in range(STEADY_WINDOW - 1):
        t.add(10.0 + 0.01 * i)
    assert not t.steady and t.changes == STEADY_WINDOW - 1
    t.add(10.0 + 0.01 * STEADY_WINDOW)
    assert t.steady
    t.add(10.0 + 0.01 * STEADY_WINDOW)  # unchanged: no new step, not counted
    assert t.changes == STEADY_WINDOW
    t.add(12.0)  # the others are now more than 10 % off the latest
    assert not t.steady
    t.add(None)
    assert t.latest == 12.0


def test_level_track_resets_steady_at_a_phase_change_and_rates_counters():
    tr = LevelTrack("r0", "locomotion")
    for i in range(STEADY_WINDOW):
        tr.feed(10 * i, {"command": 0, "progress": f"fwd {8 + 0.01 * i:.2f} back -", "work": 0.1}, phase=0)
    assert tr.costs[0].steady and tr.costs[1].latest is None
    tr.feed(5, {"command": 1, "progress": "fwd 9.0 back -"}, phase=0)  # older than the last: ignored
    assert tr.row["command"] == 0
    tr.feed(1000, {"command": 1, "progress": "fwd 8.2 back -"}, phase=1)
    assert not tr.costs[0].steady and tr.costs[0].changes == 1
    h = LevelTrack("r0", "hunger")
    h.feed(0, {"eaten_total": 2, "falls_total": 0, "food_distance": 1.5, "report_below": "", "performed": False},
           phase=None)
    h.feed(1999, {"eaten_total": 8, "falls_total": 1, "food_distance": 0.4, "report_below": "", "performed": True},
           phase=None)
    assert h.figures() == {"eaten_total": 8, "eaten_total_per_1k": 4.0, "falls_total": 1, "falls_total_per_1k": 0.5,
                           "food_distance": 0.4}


def test_leg_actions_are_the_worlds():
    from world.robot import ACTIONS

    from deploy.tools.top import LEG_ACTIONS

    assert LEG_ACTIONS == ACTIONS


def test_service_of():
    assert service_of("dacs/r0/locomotion/alive") == ("r0.locomotion", "r0", "locomotion")
    assert service_of("dacs/_world/world/alive") == ("world", "", "world")
    assert service_of("other/key") == (None, "", "")


def status(restarts=0, state="running", exits=()):
    svc = lambda name, robot, level, plugin, kind="level": {  # noqa: E731
        "name": name, "kind": kind, "robot": robot, "level": level, "plugin": plugin, "pid": 11,
        "state": "running", "restarts": 0, "max_restarts": 5, "policy": "on-failure", "exit_codes": []}
    loco = {**svc("r0.locomotion", "r0", "locomotion", "locomotion"), "restarts": restarts, "state": state,
            "exit_codes": list(exits)}
    return {"name": "supervisor", "deployment": "paper", "ticks": 16000, "telemetry_every": 10,
            "phases": [{"name": "intact", "ticks": 8000}, {"name": "crippled", "ticks": 8000}],
            "services": [loco, svc("r0.gait", "r0", "gait", "gait"), svc("world", "", "world", "", "world")]}


def health(name, ticks, pid=11, rejects=0):
    return {"name": name, "pid": pid, "state": "running", "ticks": ticks, "rejects_total": rejects, "uptime_s": 65.0}


ALIVE = ["dacs/_world/world/alive", "dacs/r0/gait/alive", "dacs/r0/locomotion/alive"]
MODES = ("forward", "backward", "left", "right")
NAMES = {"locomotion": (MODES, None), "gait": (MODES, MODES)}


def test_model_joins_tokens_health_status_and_telemetry():
    m = TopModel(NAMES.get)
    m.update(Sample(100.0, ALIVE, {n: health(n, 8000) for n in ("world", "r0.gait", "r0.locomotion")}, status()))
    tel = [("r0", "locomotion", 8090, {"command": 2, "action": [0, 3, 4, 1], "progress": "fwd 7.8 back - left 5.4 "
                                       "right 5.3", "work": 0.2}),
           ("r0", "gait", 8090, {"command": 2, "dx": 0.001, "dyaw": 0.05, "report_below": -1.0})]
    m.update(Sample(101.0, ALIVE, {"world": health("world", 8100), "r0.gait": health("r0.gait", 8100),
                                   "r0.locomotion": health("r0.locomotion", 8100, rejects=3)},
                    status(restarts=1, exits=[-9]), tel))
    f = m.frame()
    assert (f.deployment, f.tick, f.ticks, f.phase, f.ticks_per_s) == ("paper", 8100, 16000, "crippled", 100.0)
    svc = {s["name"]: s for s in f.services}
    assert list(svc) == ["r0.gait", "r0.locomotion", "world"]
    assert svc["r0.locomotion"]["restarts"] == 1 and svc["r0.locomotion"]["exit_codes"] == [-9]
    assert svc["r0.locomotion"]["rejects"] == 3 and svc["world"]["ticks_per_s"] == 100.0
    lv = {x["name"]: x for x in f.levels}
    assert lv["r0.locomotion"]["command"] == "left" and lv["r0.gait"]["command"] == "left"
    assert lv["r0.locomotion"]["action"] == ["hold", "h_ex", "h_rt", "v_ex"] and lv["r0.gait"]["action"] is None
    assert [(c["command"], c["cost"]) for c in lv["r0.locomotion"]["costs"]] == [
        ("forward", 7.8), ("backward", None), ("left", 5.4), ("right", 5.3)]
    assert lv["r0.locomotion"]["figures"] == {"work": 0.2}
    assert lv["r0.gait"]["figures"] == {"dx": 0.001, "dyaw": 0.05, "report_below": -1.0}


def test_model_shows_a_restarting_level_from_the_supervisor():
    m = TopModel()
    alive = [k for k in ALIVE if "locomotion" not in k]
    m.update(Sample(1.0, alive, {"world": health("world", 10), "r0.gait": health("r0.gait", 10)},
                    status(restarts=2, state="restarting", exits=[1, -9])))
    svc = {s["name"]: s for s in m.frame().services}
    assert svc["r0.locomotion"]["state"] == "restarting" and svc["r0.locomotion"]["ticks_per_s"] is None
    assert svc["r0.locomotion"]["restarts"] == 2


def test_model_without_a_supervisor():
    m = TopModel()
    m.update(Sample(1.0, ALIVE, {"world": health("world", 10)}, None,
                    [("r0", "locomotion", 9, {"command": 1, "progress": "fwd 3.0 back -"})]))
    f = m.frame()
    assert f.phase is None and f.deployment is None and f.tick == 10
    assert {s["name"]: s["restarts"] for s in f.services} == {"r0.gait": None, "r0.locomotion": None, "world": None}
    assert f.levels[0]["command"] == 1 and [c["command"] for c in f.levels[0]["costs"]] == ["fwd", "back"]


def test_render_plain_text():
    from rich.console import Console

    m = TopModel(NAMES.get)
    hs = {n: health(n, 100) for n in ("world", "r0.gait", "r0.locomotion")}
    m.update(Sample(1.0, ALIVE, hs, status()))
    m.update(Sample(2.0, ALIVE, {n: health(n, 260) for n in hs}, status(restarts=1, exits=[-9]),
                    [("r0", "locomotion", 250, {"command": 0, "progress": "fwd 138.0 back - left - right -"})]))
    c = Console(record=True, width=140, force_terminal=False, no_color=True)
    c.print(render(m.frame()))
    text = c.export_text()
    assert "dacs top · paper" in text and "tick 260/16000" in text and "phase intact" in text
    row = next(line.split() for line in text.splitlines() if line.split()[:1] == ["r0.locomotion"])
    assert row == ["r0.locomotion", "r0", "11", "running", "260", "160", "1", "-9", "0", "0:01:05"]
    assert any(line.split() == ["r0.locomotion", "forward", "138", "1", "learning"] for line in text.splitlines())
    assert any(line.split() == ["r0.locomotion", "backward", "-", "0", "no", "steps", "yet"]
               for line in text.splitlines())
