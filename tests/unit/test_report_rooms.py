"""The report of a run in a world of rooms (deploy.reports.rooms), from a hand-made run folder."""
import csv
import json
import math
from pathlib import Path

from deploy.reports.plugin import load_report
from deploy.reports.forage_measures import command_shares
from deploy.reports.rooms import RoomsReport, doorway_crossings, find_levels, room_visits
from deploy.run.deployment import load_deployment
from world import load_world_file

ROOT = Path(__file__).resolve().parents[2]
ROOMS = ROOT / "deploy" / "rooms.toml"
TICKS = 400
# the body's way (tick, x, y): sw -> doorway 0 -> se (a meal at f0) -> doorway 1 -> ne -> doorway 2 -> nw (a meal)
WAY = [(0, -1.5, -1.5), (100, 0.0, -2.1), (160, 1.5, -1.5), (220, 2.1, 0.0), (260, 1.5, 1.5), (300, 0.0, 2.1),
       (360, -1.5, 1.5), (399, -1.6, 1.4)]
MEALS = (160, 360)
# the global level's action (a navigation command) from each tick on
SENT = [(0, 1), (100, 0), (160, 2), (220, 3), (300, 0), (350, 4)]


def _at(t: int) -> tuple[float, float]:
    for (t0, x0, y0), (t1, x1, y1) in zip(WAY, WAY[1:]):
        if t0 <= t <= t1:
            f = (t - t0) / (t1 - t0)
            return x0 + f * (x1 - x0), y0 + f * (y1 - y0)
    raise ValueError(t)


def _sent(t: int) -> int:
    return [a for t0, a in SENT if t0 <= t][-1]


def _write(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _run(tmp_path: Path, with_global: bool = True) -> None:
    """A 400-tick run folder. The global trace's room is the body's, but for a flip back
    into sw and out again on ticks 101-102 (two more crossings of doorway 0) and a jump to
    se on tick 390 (two changes of room no doorway joins)."""
    spec = load_world_file(ROOT / "world" / "rooms.toml")
    trace = tmp_path / "trace"
    trace.mkdir()
    eaten = lambda t: sum(t >= m for m in MEALS)  # noqa: E731
    _write(trace / "r0.hunger.csv", [
        {"tick": t, "phase": 0, "command": 0, "state": "0", "action": 0, "judged": 0, "r_e": 0.0,
         "r_g": 0.0 if t in MEALS else -1.0, "r_s": 0.0, "r_t": -1.0, "performed": int(t in MEALS),
         "food_distance": 1.0, "eaten_total": eaten(t), "falls_total": 0, "x": _at(t)[0], "y": _at(t)[1],
         "report_below": ""} for t in range(TICKS)])
    if with_global:
        room = {t: spec.room_at(*_at(t)) for t in range(TICKS)}
        room[101] = 0
        room[390] = 1
        _write(trace / "r0.global.csv", [
            {"tick": t, "phase": 0, "command": 0, "state": f"{room[t]} 1", "action": _sent(t), "judged": 0,
             "r_e": 0.0, "r_g": -1.0, "r_s": 0.0, "r_t": -1.0, "performed": 0, "room": room[t], "food_room": 1,
             "eaten": int(t in MEALS)} for t in range(TICKS)])
    # navigation: left every fourth tick, else forward; right throughout under seek_door_3; a wall on 50-59
    _write(trace / "r0.navigation.csv", [
        {"tick": t, "phase": 0, "command": _sent(t) if with_global else 0, "state": "0 1 0 0 0",
         "action": 3 if with_global and _sent(t) == 4 else 2 if t % 4 == 0 else 0, "judged": 0, "r_e": 0.0,
         "r_g": -1.0, "r_s": 0.0, "r_t": -1.0, "performed": 0, "food_distance": 1.0, "food_bearing": 0.0,
         "eaten": int(t in MEALS), "wall": int(50 <= t < 60)} for t in range(TICKS)])


def _deployment():
    return load_deployment(ROOMS).with_overrides(ticks=TICKS)


def test_rooms_is_the_kind_of_deploy_rooms():
    assert load_report("rooms") is RoomsReport
    assert load_deployment(ROOMS).report["kind"] == "rooms"


def test_measures():
    pairs = [(0, 0), (1, 1), (2, 1), (3, ""), (4, 9), (5, 0)]   # ticks 3, 4 and 5 do not count
    assert command_shares(pairs, 0, 5, ("a", "b")) == {"a": 0.3333, "b": 0.6667}
    assert command_shares([], 0, 5, ("a", "b")) == {"a": None, "b": None}
    doors = [(0, 1), (1, 3), (3, 2), (2, 0)]
    rooms = [(0, 0), (1, 0), (2, 1), (3, 0), (4, 1), (5, 3), (6, 0), (7, 2), (9, 2), (10, 0)]
    assert doorway_crossings(rooms, doors) == ([3, 1, 0, 2], 1)   # 3 -> 0: no doorway joins them
    assert doorway_crossings(rooms, doors, 2, 5) == ([3, 0, 0, 0], 0)   # by the tick arrived at
    assert room_visits([(0, 0), (1, 0), (2, 3), (3, -1)], ["sw", "se", "nw", "ne"]) == \
        {"sw": 0.5, "se": 0.0, "nw": 0.0, "ne": 0.25, "none": 0.25}


def test_rooms_report_of_a_hand_made_run(tmp_path):
    _run(tmp_path)
    summary = RoomsReport().build(_deployment(), tmp_path, wall_s=1.5)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    assert summary["levels"] == {"navigation": "navigation_rooms", "global": "navigation_global", "top": "hunger"}
    assert summary["food"] == 2 and summary["food_per_1000"] == 5.0
    assert summary["first_quarter_food_per_1000"] == 0.0 and summary["late_food_per_1000"] == 10.0
    assert summary["wall_ticks_per_1000"] == 25.0 and summary["late_wall_ticks_per_1000"] == 0.0
    assert summary["phases"]["intact"]["food"] == 2
    # crossings: doorway 0 three times (the flip on 101-102), 1 and 2 once, 3 never; the jump to se twice elsewhere
    assert [d["crossings"] for d in summary["doorway_crossings"]] == [3, 1, 1, 0]
    assert summary["doorway_crossings"][0]["rooms"] == ["sw", "se"]
    assert summary["crossings_total"] == 5 and summary["other_room_changes"] == 2
    visits = summary["room_visits"]
    assert set(visits) == {"sw", "se", "nw", "ne"} and math.isclose(sum(visits.values()), 1.0, abs_tol=1e-3)
    assert visits["sw"] == 0.2525 and summary["room_source"] == "global"   # ticks 0-99 and 101
    g = summary["global_command_shares"]
    assert list(g) == ["first quarter", "last quarter"]
    assert g["first quarter"]["seek_door_0"] == 1.0
    assert g["last quarter"] == {"seek_food": 0.5, "seek_door_0": 0.0, "seek_door_1": 0.0, "seek_door_2": 0.0,
                                 "seek_door_3": 0.5}
    for s in g.values():
        assert math.isclose(sum(s.values()), 1.0, abs_tol=1e-3)
    m = summary["navigation_mode_shares"]
    assert m["first quarter"]["seek_door_0"] == {"ticks": 100, "shares": {"forward": 0.75, "backward": 0.0,
                                                                          "left": 0.25, "right": 0.0}}
    assert m["first quarter"]["seek_food"] == {"ticks": 0, "shares": dict.fromkeys(
        ("forward", "backward", "left", "right"))}
    assert m["last quarter"]["seek_food"]["ticks"] == 50 and m["last quarter"]["seek_food"]["shares"]["left"] == 0.26
    assert m["last quarter"]["seek_door_3"]["shares"]["right"] == 1.0
    for w in m.values():
        for c in w.values():
            if c["ticks"]:
                assert math.isclose(sum(c["shares"].values()), 1.0, abs_tol=1e-3)
    md = (tmp_path / "report.md").read_text()
    for f in ("paths.png", "meals.png", "global_commands.png", "navigation_modes.png"):
        assert (tmp_path / f).stat().st_size > 10_000 and f"]({f})" in md, f
    assert "| first quarter | 0.000 | 1.000 | 0.000 | 0.000 | 0.000 |" in md
    assert "| seek_door_0 | first quarter | 100 | 0.750 | 0.000 | 0.250 | 0.000 |" in md
    assert "| 0 | sw-se | 3 |" in md
    assert "(no checkpoint r0.global.ckpt)" in md


def test_rooms_report_of_a_two_level_stack(tmp_path):
    """Without a global level: its parts are left out, the rooms come from the position."""
    _run(tmp_path, with_global=False)
    dep = _deployment()
    robot = dep.robots[0]
    robot.levels[:] = [lv for lv in robot.levels if lv.name != "global"]
    assert find_levels(robot)[1] is None
    summary = RoomsReport().build(dep, tmp_path)
    assert summary["levels"]["global"] is None and summary["global_command_shares"] is None
    assert summary["room_source"] == "position"
    assert [d["crossings"] for d in summary["doorway_crossings"]] == [1, 1, 1, 0]
    assert summary["other_room_changes"] == 0
    assert math.isclose(sum(summary["room_visits"].values()), 1.0, abs_tol=1e-3)
    only = summary["navigation_mode_shares"]["first quarter"]
    assert only["seek_food"]["ticks"] == 100 and only["seek_door_0"]["ticks"] == 0
    assert not (tmp_path / "global_commands.png").exists()
    md = (tmp_path / "report.md").read_text()
    assert "global_commands.png" not in md and "## The global level" not in md
    for f in ("paths.png", "meals.png", "navigation_modes.png"):
        assert (tmp_path / f).stat().st_size > 10_000, f


def test_rooms_report_of_the_hand_written_stack(tmp_path):
    """The same level names with the hand-written plugins (the report reads the same columns)."""
    _run(tmp_path)
    dep = _deployment()
    nav, glob, _ = find_levels(dep.robots[0])
    nav.plugin, nav.params, glob.plugin, glob.params = "navigation_steer_rooms", {}, "navigation_planner", {}
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "r0.global.ckpt").write_bytes(b"")
    summary = RoomsReport().build(dep, tmp_path)
    assert summary["levels"]["global"] == "navigation_planner"
    assert [d["crossings"] for d in summary["doorway_crossings"]] == [3, 1, 1, 0]
    assert "(level global is not adaptive: plugin navigation_planner)" in (tmp_path / "report.md").read_text()
