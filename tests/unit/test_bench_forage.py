"""``dacs bench forage`` and the forage run report: the pure parts (command shares,
stuck episodes, the rolling meal rate, the lost command), the figures from hand-made
data, the report of a hand-made run, and one tiny bench run."""
import csv
import json
import math
from pathlib import Path

import matplotlib.image as mpimg
import pytest

from deploy.bench.forage import bench_forage, lost_mode, plot_forage
from deploy.reports.forage_measures import (COMMANDS, command_shares, plot_window, rolling_rate, stuck_episodes,
                                    stuck_stretches)
from deploy.run.deployment import PhaseDecl, load_deployment
from deploy.reports.forage import ForageReport, fault_note, shares_table

FORAGE = Path(__file__).resolve().parents[2] / "deploy" / "forage.toml"


def test_commands_are_the_navigators_action_indices():
    from services.levels.progress import MODES

    assert COMMANDS == MODES


# ---------------------------------------------------------------- command shares

def test_command_shares_count_the_ticks_in_the_window():
    # ticks 0-9: forward x4, left x3, right x2, backward x1
    acts = dict(enumerate([0, 0, 0, 0, 2, 2, 2, 3, 3, 1]))
    assert command_shares(acts, 0, 10) == {"forward": 0.4, "backward": 0.1, "left": 0.3, "right": 0.2}
    assert command_shares(acts, 4, 8) == {"forward": 0.0, "backward": 0.0, "left": 0.75, "right": 0.25}
    assert command_shares(list(acts.items()), 4, 8) == command_shares(acts, 4, 8)  # pairs too
    s = command_shares(acts, 0, 10)
    assert math.isclose(sum(s.values()), 1.0)


def test_command_shares_skip_ticks_without_a_command():
    acts = {0: "1", 1: "", 2: None, 3: "1", 5: "3"}   # trace cells (strings), blanks, a missing tick 4
    assert command_shares(acts, 0, 6) == {"forward": 0.0, "backward": round(2 / 3, 4), "left": 0.0,
                                          "right": round(1 / 3, 4)}
    assert command_shares(acts, 10, 20) == {c: None for c in COMMANDS}


# ---------------------------------------------------------------- stuck episodes

def _still(n, at=(0.0, 0.0)):
    return [at] * n


def test_a_body_that_stays_put_without_eating_is_one_episode():
    assert stuck_stretches([], _still(3000), 0, 3000) == [(0, 3000)]
    assert stuck_episodes([], _still(3000), 0, 3000) == 1


def test_more_than_1000_ticks_counts_and_exactly_1000_does_not():
    assert stuck_episodes([], _still(1000), 0, 1000) == 0
    assert stuck_episodes([], _still(1001), 0, 1001) == 1


def test_a_meal_ends_the_stretch_and_the_next_begins_after_it():
    assert stuck_stretches([1500], _still(3000), 0, 3000) == [(0, 1500), (1501, 3000)]
    assert stuck_stretches([800], _still(3000), 0, 3000) == [(801, 3000)]   # 800 ticks before: too short
    assert stuck_episodes([600, 1200, 1800, 2400], _still(3000), 0, 3000) == 0


def test_walking_is_never_stuck():
    walk = [(0.01 * t, 0.0) for t in range(5000)]   # 1 cm a tick: 0.5 m in 50 ticks
    assert stuck_episodes([], walk, 0, 5000) == 0


def test_walking_into_a_wall_and_held_there_is_one_episode():
    # 2 m at 1 cm a tick (ticks 0-199), then held at (2, 0) for 1,500 ticks
    pos = [(0.01 * t, 0.0) for t in range(200)] + _still(1500, (2.0, 0.0))
    (a, b), = stuck_stretches([], pos, 0, len(pos))
    assert b == len(pos) and 149 <= a < 200   # it began within 0.5 m (50 ticks) of where it is held


def test_turning_on_the_spot_is_stuck():
    # the body's centre swings on a 10 cm circle: a turn on the spot, 2,000 ticks
    pos = [(0.1 * math.cos(t / 50), 0.1 * math.sin(t / 50)) for t in range(2000)]
    assert stuck_episodes([], pos, 0, 2000) == 1


def test_stuck_episodes_stay_inside_the_phase_and_take_a_mapping():
    pos = _still(4000)
    assert stuck_stretches([], pos, 1000, 2500) == [(1000, 2500)]
    assert stuck_stretches([], dict(enumerate(pos)), 1000, 2500) == [(1000, 2500)]
    assert stuck_episodes([], pos, 1000, 1900) == 0
    # a tick without a position neither ends nor extends: 1,001 ticks counted from the first seen
    gappy = {t: (0.0, 0.0) for t in range(2000) if t % 100}
    assert stuck_stretches([], gappy, 0, 2000) == [(1, 2000)]


def test_a_fall_put_back_at_the_start_ends_a_stretch():
    pos = _still(800, (1.0, 1.0)) + _still(800, (-2.0, 0.0))   # put back after a fall at tick 800
    assert stuck_stretches([], pos, 0, 1600) == []
    assert stuck_stretches([], pos, 0, 1600, min_ticks=700) == [(0, 800), (800, 1600)]


# ---------------------------------------------------------------- the rolling rate

def test_rolling_rate_over_a_trailing_window():
    ticks, rates = rolling_rate([0, 5, 12, 25], 0, 30, window=10, step=5)
    assert ticks == [10, 15, 20, 25, 30]
    # [0, 10): 0, 5; [5, 15): 5, 12; [10, 20): 12; [15, 25): none; [20, 30): 25
    assert rates == [200.0, 200.0, 100.0, 0.0, 100.0]


def test_rolling_rate_edges():
    assert rolling_rate([3, 40], 0, 20, window=20) == ([20], [50.0])   # 40 is outside the span
    assert rolling_rate([1, 2], 0, 10, window=20) == ([], [])          # a window longer than the span
    with pytest.raises(ValueError):
        rolling_rate([], 0, 10, window=0)
    assert plot_window(40000) == 2000 and plot_window(900) == 225 and plot_window(2) == 1


# ---------------------------------------------------------------- the lost command

def test_the_lost_command_has_the_least_ratio_to_intact():
    # the severe phase's fault FR.h+FL.v in docs/severe-fault.md
    assert lost_mode({"forward": 0.57, "backward": 0.57, "left": 0.10, "right": 0.44}) == "left"
    assert lost_mode({"forward": 0.9, "backward": float("nan"), "left": 0.5, "right": -0.2}) == "right"
    assert lost_mode({"forward": float("nan")}) is None


# ---------------------------------------------------------------- the figures

def _result(seeds=(1, 2)):
    shares = [{"forward": 0.5, "backward": 0.1, "left": 0.2, "right": 0.2},
              {"forward": 0.6, "backward": 0.1, "left": 0.0, "right": 0.3}]
    runs = [{"seed": s, **{f"learned_{ph}": {"command_shares": shares[i % 2]} for ph in ("intact", "severe")}}
            for i, s in enumerate(seeds)]
    return {"seeds": list(seeds), "pretrain_ticks": 8000, "late_fraction": 0.25, "runs": runs,
            "severe": {"lost_command": "left"}}


def test_plot_forage_draws_a_png(tmp_path):
    phases = [("intact", 0, 4000), ("severe", 4000, 4000)]
    eaten = {"learned": [list(range(50, 8000, 97)), list(range(10, 8000, 150))],
             "scripted": [list(range(0, 8000, 80)), list(range(0, 8000, 70))],
             "random": [[100, 3000, 7000], []]}
    path = tmp_path / "forage.png"
    plot_forage(_result(), eaten, phases, path, window=1000, notes={"severe": "leg0 h, leg1 v off"})
    img = mpimg.imread(path)
    assert img.shape[1] > 1200 and img.shape[0] > 400
    plot_forage(_result(seeds=(3,)), {k: v[:1] for k, v in eaten.items()}, phases, tmp_path / "one.png", 1000)
    assert (tmp_path / "one.png").stat().st_size > 0


def test_fault_note_and_shares_table():
    assert fault_note(PhaseDecl("severe", 10, [{"robot": "r0", "leg": 0, "direction": "h", "disabled": True},
                                               {"robot": "r0", "leg": 1, "direction": "v", "disabled": True}])) \
        == "leg0 h, leg1 v off"
    assert fault_note(PhaseDecl("restored", 10, [{"robot": "r0", "leg": 0, "direction": "h", "disabled": False}])) \
        == "actuators restored"
    assert fault_note(PhaseDecl("intact", 10)) == ""
    s = {"forward": 0.5, "backward": None, "left": 0.25, "right": 0.25}
    lines = shares_table({"intact": {"command_shares": s, "late_command_shares": s}})
    assert lines[0].startswith("| phase |") and lines[2] == "| intact | whole | 0.500 | - | 0.250 | 0.250 |"
    assert len(lines) == 4


def _write(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def test_forage_report_of_a_hand_made_run(tmp_path):
    """A 400-tick run of the scripted navigator: 200 ticks intact, 200 severe; it eats on
    ticks 30 and 60 and sends forward except left in ticks 150-199 and right in 350-399."""
    dep = load_deployment(FORAGE).with_overrides(ticks=400)
    nav = dep.robots[0].levels[1]
    nav.plugin, nav.params = "navigation_steer", {}
    trace = tmp_path / "trace"
    trace.mkdir()
    _write(trace / "r0.hunger.csv", [
        {"tick": t, "phase": t // 200, "performed": int(t in (30, 60)), "r_g": 0.0, "food_distance": 1.0,
         "eaten_total": (t >= 30) + (t >= 60), "falls_total": 0, "x": -2.0 + 0.01 * min(t, 100), "y": 0.0,
         "report_below": ""} for t in range(400)])
    _write(trace / "r0.navigation.csv", [
        {"tick": t, "phase": t // 200, "command": 0, "action": 2 if 150 <= t < 200 else 3 if t >= 350 else 0,
         "performed_below": 0, "food_distance": 1.0, "eaten": 0, "wall": 0} for t in range(400)])
    summary = ForageReport().build(dep, tmp_path)
    ph = summary["phases"]
    assert ph["intact"]["food"] == 2 and ph["severe"]["food"] == 0
    assert ph["intact"]["late_command_shares"] == {"forward": 0.0, "backward": 0.0, "left": 1.0, "right": 0.0}
    assert ph["intact"]["command_shares"] == {"forward": 0.75, "backward": 0.0, "left": 0.25, "right": 0.0}
    assert ph["severe"]["late_command_shares"] == {"forward": 0.0, "backward": 0.0, "left": 0.0, "right": 1.0}
    assert ph["intact"]["stuck_episodes"] == 0   # 200 ticks: too short to be stuck
    assert json.loads((tmp_path / "summary.json").read_text())["phases"] == ph
    md = (tmp_path / "report.md").read_text()
    for f in ("meals.png", "commands.png", "path_intact.png", "path_severe.png"):
        assert (tmp_path / f).stat().st_size > 0 and f"]({f})" in md, f
    assert "| intact | last quarter | 0.000 | 0.000 | 1.000 | 0.000 |" in md


def test_bench_forage_tiny_run(tmp_path):
    """Every key, from a run of a few hundred ticks (about 10 s on two cores)."""
    r = bench_forage(seeds=1, ticks=240, pretrain=60, restore=0, scratch=True, workers=2,
                     plot=tmp_path / "f.png")
    assert r["severe"]["lost_command"] == "left"   # measured by deploy.bench.fault_survey
    assert r["phase_ticks"] == {"intact": 120, "severe": 120} and r["scratch"]["ticks"] == 120
    run = r["runs"][0]
    for n in ("learned", "scripted", "random"):
        for ph in ("intact", "severe"):
            s = run[f"{n}_{ph}"]["command_shares"]
            assert list(s) == list(COMMANDS) and math.isclose(sum(s.values()), 1.0, abs_tol=1e-3)
            assert run[f"{n}_{ph}"]["stuck_episodes"] == 0
    assert r["intact"]["lost_command_share"] == run["learned_intact"]["command_shares"]["left"]
    assert r["severe"]["lost_command_share"] == run["learned_severe"]["command_shares"]["left"]
    assert set(r["stuck_episodes"]) == {"learned", "scripted", "random"}
    assert set(run["scratch"]) == {"learned", "scripted", "ratio"}
    assert r["elapsed_s"] > 0 and (tmp_path / "f.png").stat().st_size > 0 and "restored" not in r
