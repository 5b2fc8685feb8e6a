"""``dacs bench rooms``: the pure parts (the stacks' deployments, the stuck share, the
decision shares, a run's figures from hand-written traces, the JSON from hand-made
runs, the figure); no physics."""
import csv
import math

import matplotlib.image as mpimg
import pytest

import deploy.bench.rooms as rooms
from deploy.reports.forage_measures import command_shares
from deploy.bench.rooms import (STACKS, navigation_decisions, plot_rooms, rooms_deployment,
                                run_figures, stalled, stuck_share)
from deploy.run.deployment import DeploymentError
from services.levels.rooms import COMMANDS as ROOMS_COMMANDS


# ---------------------------------------------------------------- the stacks

def _plugins(dep):
    return [(lv.name, lv.plugin, lv.params) for lv in dep.robots[0].levels]


def test_each_stack_replaces_the_levels_plugins():
    file = _plugins(rooms_deployment("learned3"))
    assert [(n, p) for n, p, _ in file] == [("locomotion", "locomotion"), ("navigation", "navigation_rooms"),
                                             ("global", "navigation_global"), ("hunger", "hunger")]
    want = {"learned_global": ["locomotion", "navigation_steer_rooms", "navigation_global", "hunger"],
            "scripted3": ["locomotion", "navigation_steer_rooms", "navigation_planner", "hunger"],
            "scripted2": ["locomotion", "navigation_steer", "hunger"],
            "random": ["locomotion", "navigation_random", "hunger"]}
    for stack, plugins in want.items():
        got = _plugins(rooms_deployment(stack))
        assert [p for _, p, _ in got] == plugins, stack
        # a replaced level has no params; the others keep the file's
        for (name, plugin, params), (fname, fplugin, fparams) in zip(got, [x for x in file if x[0] in
                                                                         {g[0] for g in got}]):
            assert name == fname
            assert params == ({} if plugin != fplugin else fparams)
    assert set(STACKS) == {"learned3", "learned_global", "scripted3", "scripted2", "random"}


def test_a_stack_scales_the_run_takes_the_seed_and_the_pretrained_folder(tmp_path):
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "r0.locomotion.ckpt").write_bytes(b"")
    dep = rooms_deployment("scripted2", seed=7, ticks=1500, pre_dir=str(tmp_path))
    assert dep.seed == 7 and dep.ticks == 1500 and [p.name for p in dep.phases] == ["intact"]
    assert dep.init_checkpoint("r0", "locomotion") == tmp_path / "checkpoints" / "r0.locomotion.ckpt"
    assert dep.init_checkpoint("r0", "navigation") is None
    assert rooms_deployment("learned3").init_from is None          # scratch: no --init
    assert rooms_deployment("learned3").ticks == 20000             # the file's


def test_a_bad_stack_name_is_an_error():
    with pytest.raises(DeploymentError, match="scripted3"):
        rooms_deployment("scripted4")
    with pytest.raises(DeploymentError):
        rooms_deployment("scratch")   # scratch is learned3 without --init, not a stack


# ---------------------------------------------------------------- the stuck share

def test_stalled_is_less_than_5_cm_over_the_50_ticks_before():
    walk = {t: (0.002 * t, 0.0) for t in range(200)}    # 0.2 cm a tick: 10 cm in 50 ticks
    crawl = {t: (0.0009 * t, 0.0) for t in range(200)}  # 4.5 cm in 50 ticks
    assert not any(stalled(walk, t) for t in range(200))
    assert all(stalled(crawl, t) for t in range(50, 200))
    assert not any(stalled(crawl, t) for t in range(50))    # nothing 50 ticks before
    assert not stalled({100: (0, 0)}, 100)                   # a tick without a position 50 before


def test_stuck_share_counts_wall_or_stalled_ticks_once():
    # ticks 0-99 walking at 1.3 cm a tick, 100-199 held still, 200-299 walking again
    pos = {t: (0.013 * min(t, 100) + 0.013 * max(0, t - 200), 0.0) for t in range(300)}
    # stalled: less than 5 cm from 50 ticks before: 147-203 (the hold, from 3.8 ticks' walk short of it)
    st = [t for t in range(300) if stalled(pos, t)]
    assert st == list(range(147, 204))
    wall = list(range(100, 150)) + list(range(180, 190))   # 147-149, 180-189 are stalled as well: counted once
    assert stuck_share(wall, pos, 0, 300) == round((50 + 57 - 3) / 300, 4)
    assert stuck_share([], pos, 0, 100) == 0.0
    assert stuck_share(wall, pos, 100, 150) == 1.0
    assert stuck_share(wall, pos, 5, 5) is None


# ---------------------------------------------------------------- the decision shares

def test_index_shares_of_the_global_levels_commands():
    acts = {0: "0", 1: "0", 2: "3", 3: "3", 4: "", 5: "1", 6: "0", 7: None}
    s = command_shares(acts, 0, 8, ROOMS_COMMANDS)
    assert s == {"seek_food": 0.5, "seek_door_0": round(1 / 6, 4), "seek_door_1": 0.0,
                 "seek_door_2": round(2 / 6, 4), "seek_door_3": 0.0}
    assert math.isclose(sum(s.values()), 1.0, abs_tol=1e-3)
    assert command_shares(acts, 2, 4, ROOMS_COMMANDS)["seek_door_2"] == 1.0
    assert command_shares(acts, 10, 20, ROOMS_COMMANDS) == {c: None for c in ROOMS_COMMANDS}


def test_navigation_decisions_per_command_in_force():
    commands = {t: (0 if t < 6 else 2) for t in range(10)}          # seek_food, then seek_door_1
    actions = dict(enumerate([0, 0, 0, 2, 2, 3, 1, 1, 0, 0]))       # forward, backward, left, right
    d = navigation_decisions(commands, actions, 0, 10, ROOMS_COMMANDS)
    assert d["seek_food"] == {"forward": 0.5, "backward": 0.0, "left": round(2 / 6, 4), "right": round(1 / 6, 4)}
    assert d["seek_door_1"] == {"forward": 0.5, "backward": 0.5, "left": 0.0, "right": 0.0}
    assert d["seek_door_0"] == {"forward": None, "backward": None, "left": None, "right": None}
    late = navigation_decisions(commands, actions, 8, 10, ROOMS_COMMANDS)
    assert late["seek_food"]["forward"] is None and late["seek_door_1"]["forward"] == 1.0


# ---------------------------------------------------------------- a run's figures from its traces

def _write(path, fields, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(fields)
        for r in rows:
            w.writerow([r.get(k, "") for k in fields])


def _traces(out, ticks, meals, wall, still_from, with_global=True):
    """A run of ``ticks`` ticks: walking at 1.3 cm a tick, still from ``still_from``;
    seek_food in force, seek_door_2 from the middle."""
    hunger, nav, glob = [], [], []
    for t in range(ticks):
        x = 0.013 * min(t, still_from)
        hunger.append({"tick": t, "phase": 0, "performed": int(t in meals), "x": x, "y": 0.0, "falls_total": 0})
        cmd = 0 if t < ticks // 2 or not with_global else 3
        nav.append({"tick": t, "phase": 0, "command": cmd, "action": t % 4, "wall": int(t in wall)})
        glob.append({"tick": t, "phase": 0, "action": cmd, "room": 0, "food_room": 1})
    _write(out / "trace" / "r0.hunger.csv", ["tick", "phase", "performed", "r_g", "x", "y", "falls_total"], hunger)
    _write(out / "trace" / "r0.navigation.csv", ["tick", "phase", "command", "action", "wall"], nav)
    if with_global:
        _write(out / "trace" / "r0.global.csv", ["tick", "phase", "action", "room", "food_room"], glob)


def test_run_figures_of_a_three_level_run(tmp_path):
    dep = rooms_deployment("scripted3", ticks=400)
    meals = [10, 150, 310, 320, 390]
    _traces(tmp_path, 400, meals, wall=set(range(0, 20)), still_from=300)
    f = run_figures(tmp_path, dep, late=0.25)
    assert f["ticks"] == 400 and f["late_from"] == 300
    assert f["eaten_ticks"] == meals and f["food_total"] == 5
    assert f["food_per_1000"] == 30.0                # 3 meals in the last 100 ticks
    assert f["food_per_1000_run"] == 12.5            # 5 in 400
    # wall 0-19 (nothing 50 ticks before to be stalled against), stalled from 347 (less than
    # 5 cm walked in the 50 ticks before) to the end: 20 + 53 ticks
    assert f["stuck_share"] == round(73 / 400, 4)
    assert f["stuck_share_late"] == round(53 / 100, 4)
    g = f["decisions"]["global"]
    assert g == {"seek_food": 0.0, "seek_door_0": 0.0, "seek_door_1": 0.0, "seek_door_2": 1.0, "seek_door_3": 0.0}
    nav = f["decisions"]["navigation"]
    assert list(nav) == list(ROOMS_COMMANDS)
    assert nav["seek_door_2"] == {"forward": 0.25, "backward": 0.25, "left": 0.25, "right": 0.25}
    assert nav["seek_food"]["forward"] is None      # not in force late


def test_run_figures_of_a_two_level_run_have_no_global_decisions(tmp_path):
    dep = rooms_deployment("scripted2", ticks=200)
    _traces(tmp_path, 200, [], wall=set(), still_from=1000, with_global=False)
    f = run_figures(tmp_path, dep, late=0.5)
    assert f["food_per_1000"] == 0.0 and f["stuck_share"] == 0.0
    assert f["decisions"]["global"] is None
    assert list(f["decisions"]["navigation"]) == ["seek_food"]


# ---------------------------------------------------------------- the JSON from hand-made runs

def _fake_figures(seed, stack, ticks, rate):
    """A run eating every 1000 / rate ticks."""
    every = int(1000 / rate) if rate else None
    eaten = list(range(every, ticks, every)) if every else []
    lo = int(ticks * 0.75)
    glob = {c: (1.0 if c == "seek_food" else 0.0) for c in ROOMS_COMMANDS} if stack in rooms.THREE + ("scratch",) \
        else None
    return {"seed": seed, "stack": stack, "ticks": ticks, "late_from": lo,
            "food_per_1000": round(1000.0 * sum(lo <= t for t in eaten) / (ticks - lo), 3),
            "food_per_1000_run": round(1000.0 * len(eaten) / ticks, 3), "food_total": len(eaten),
            "stuck_share": 0.1 * seed if stack == "scripted2" else 0.0, "stuck_share_late": 0.0,
            "decisions": {"global": glob, "navigation": {}}, "eaten_ticks": eaten, "wall_s": 0.0}


RATES = {"learned3": 10, "learned_global": 8, "scripted3": 20, "scripted2": 4, "random": 1, "scratch": 5}


def test_the_json_from_hand_made_runs(monkeypatch):
    seen = {}

    def fake_jobs(pre_jobs, ready, scratch_jobs, after, workers, t0, total, **kw):
        seen.update(pre=pre_jobs, scratch=scratch_jobs, total=total, workers=workers)
        jobs = list(ready) + [j for s, _, _ in pre_jobs for j in after(s, f"/pre/{s}")] + list(scratch_jobs)
        seen["jobs"] = jobs
        return {}, [_fake_figures(j[0], j[6], 8000, RATES[j[6]]) for j in jobs]

    monkeypatch.setattr(rooms, "run_jobs", fake_jobs)
    out = rooms.bench_rooms(seeds=2, first_seed=3, ticks=8000, pretrain=500, window=1000, workers=4)
    assert seen["total"] == 2 + 2 * 5 + 2 and seen["workers"] == 4
    assert {j[3] for j in seen["jobs"] if j[6] != "scratch"} == {"/pre/3", "/pre/4"}
    assert [j[3] for j in seen["jobs"] if j[6] == "scratch"] == [None, None]
    assert out["seeds"] == [3, 4] and out["ticks"] == 8000 and out["pretrain_ticks"] == 500
    assert out["learned3_food_per_1000"] == 10.0 and out["scripted3_food_per_1000"] == 20.0
    assert out["learned3_vs_scripted3"] == 0.5 and out["learned3_vs_scripted2"] == 2.5
    assert out["learned_global_vs_scripted3"] == 0.4
    assert out["stuck_share_scripted2"] == pytest.approx(0.35)
    assert out["ticks_to_90"] is None                  # learned3 never reaches 0.9 x scripted3's 20
    assert out["scratch"]["learned3_food_per_1000"] == 5.0 and out["scratch"]["ratio"] == 0.25
    assert out["scratch"]["ticks_to_half"] is None    # 5 < 0.5 x 20
    assert out["decisions"]["learned3"]["seek_food"] == 1.0
    assert set(out["runs"][0]) >= {"seed", *STACKS, "scratch", "ticks_to_90", "learned3_vs_scripted3"}
    for key in ("late_fraction", "window", "workers", "elapsed_s"):
        assert key in out
    RATES["learned3"] = 19   # 19 >= 0.9 x 20: reached once the window holds 19 meals (at tick 1000 + ...)
    try:
        out = rooms.bench_rooms(seeds=1, ticks=8000, pretrain=0, window=1000, workers=1)
    finally:
        RATES["learned3"] = 10
    assert out["ticks_to_90"] is not None and 1000 <= out["ticks_to_90"] <= 1100
    # with no pretraining learned3 is the scratch run: not run twice
    assert seen["pre"] == [] and seen["scratch"] == [] and seen["total"] == 5
    assert out["scratch"]["learned3_food_per_1000"] == out["learned3_food_per_1000"]
    assert out["scratch"]["ticks_to_half"] is not None
    out = rooms.bench_rooms(seeds=1, ticks=8000, pretrain=500, scratch=False, workers=1)
    assert out["scratch"] is None and seen["total"] == 1 + 5


def test_bad_options_are_errors():
    with pytest.raises(DeploymentError):
        rooms.bench_rooms(late=0)
    with pytest.raises(DeploymentError):
        rooms.bench_rooms(window=0)
    with pytest.raises(DeploymentError):
        rooms.bench_rooms(plot="/no/such/folder/x.png")


# ---------------------------------------------------------------- the figure

def test_plot_rooms_draws_a_png(tmp_path):
    runs = [{"seed": s, **{n: {"decisions": {"global": ({c: (0.6 if c == "seek_food" else 0.1) for c in
                                                          ROOMS_COMMANDS} if n in rooms.THREE else None)}}
                           for n in STACKS}} for s in (1, 2)]
    result = {"seeds": [1, 2], "runs": runs, "late_fraction": 0.25, "pretrain_ticks": 8000}
    eaten = {n: [list(range(0, 8000, 50 + 10 * i)), list(range(7, 8000, 60 + 10 * i))] for i, n in enumerate(STACKS)}
    path = tmp_path / "rooms.png"
    plot_rooms(result, eaten, 8000, path, window=1000)
    img = mpimg.imread(path)
    assert img.shape[1] > 1200 and img.shape[0] > 400
    one = {**result, "seeds": [1], "runs": runs[:1]}
    plot_rooms(one, {n: v[:1] for n, v in eaten.items()}, 8000, tmp_path / "one.png", window=1000)
    assert (tmp_path / "one.png").stat().st_size > 0
