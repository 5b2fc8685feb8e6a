"""The report's pure parts: the gait cycle found in a trace, and the late net
progress of each gait from the drive's trace."""
import math

from deploy.reports.analysis import cycle_settled, find_cycle, last_period, late_progress


def _rows(pattern, performed, n, command=0, phase=0, start=0):
    return [{"tick": str(start + i), "phase": str(phase), "command": str(command),
             "state": pattern[i % len(pattern)][0], "action": pattern[i % len(pattern)][1],
             "performed": "1" if performed[i % len(performed)] else "0"} for i in range(n)]


def test_find_cycle_wants_repeats_with_steps():
    cyc = [("1 1", "0 1"), ("1 -1", "2 0"), ("-1 -1", "3 3")]
    rows = _rows(cyc, [False, True, False], 30)
    assert find_cycle(rows) == (3, 27)
    # a repeating loop without steps at the end (a stall) is skipped for the gait before it
    stall = _rows([("0 0", "1 1"), ("0 1", "2 2")], [False], 20, start=30)
    assert find_cycle(rows + stall) == (3, 27)
    # no steps at all: no gait
    assert find_cycle(_rows(cyc, [False], 30)) is None


def test_last_period_of_a_command_in_a_phase():
    rows = _rows([("s", "a")], [False], 5, command=0) + _rows([("s", "a")], [False], 5, command=3, start=5) + \
        _rows([("s", "a")], [False], 5, command=0, start=10) + _rows([("s", "a")], [False], 5, command=0, phase=1,
                                                                     start=15)
    assert [r["tick"] for r in last_period(rows, 0, 0)] == ["10", "11", "12", "13", "14"]
    assert last_period(rows, 1, 3) == []


def test_cycle_settled_counts_back_the_periods_walking_the_last_cycle():
    a = [("1 1", "0 1"), ("1 -1", "2 0"), ("-1 -1", "3 3")]
    b = [("1 1", "0 2"), ("1 -1", "2 0"), ("-1 -1", "3 4")]
    steps = [False, True, False]
    other = [("x", "y")]
    # forward periods of 30 ticks, one other command between them, phase starting at tick 100
    plan = [b, a, a[1:] + a[:1], a]  # the third walks a's cycle from another phase of it: the same cycle
    rows, t = [], 100
    for cyc in plan:
        rows += _rows(cyc, steps, 30, command=0, start=t)
        rows += _rows(other, [False], 30, command=2, start=t + 30)
        t += 60
    got = cycle_settled(rows, 0, 0, 100)
    assert got == {"settled_at_tick": 60, "periods": 3, "cycle_length": 3}
    # the last period stalls: no settled cycle
    rows += _rows([("0 0", "1 1")], [False], 30, command=0, start=t)
    assert cycle_settled(rows, 0, 0, 100)["settled_at_tick"] is None
    assert cycle_settled(rows, 1, 0, 100) == {"settled_at_tick": None, "periods": 0, "cycle_length": None}


def test_late_progress_attributes_motion_to_the_command_in_force():
    # row t's motion is the transition into t, made under row t-1's command
    rows = [{"tick": str(t), "command": "3" if t < 5 else "0", "dx": "0.01", "dyaw": str(-math.radians(2))}
            for t in range(10)]
    p = late_progress(rows, 0, 10, late=1.0)
    assert p["right"] == 100 * 2.0 * 5 / 5      # ticks 1-5 under right: 2 degrees clockwise each
    assert p["forward"] == 100 * 1.0            # ticks 6-9 under forward: 1 cm each
    assert p["left"] is None and p["backward"] is None


def test_period_cycles_names_each_distinct_cycle_and_costs_each_period():
    from deploy.reports.analysis import period_cycles

    a = [("1 1", "0 1"), ("1 -1", "2 0"), ("-1 -1", "3 3")]
    b = [("1 1", "0 2"), ("1 -1", "2 0")]
    rows, t = [], 0
    for pattern, perf in ((a, [False, True, False]), (b, [False, True]), (a, [False, True, False]),
                          ([("z", "z")], [False])):
        rows += _rows(pattern, perf, 30, start=t)
        rows += _rows([("x", "y")], [False], 10, command=1, start=t + 30)  # another gait between periods
        t += 40
    steps = [{"tick": int(r["tick"]), "command": "forward", "cost": 5.0 + i % 2} for i, r in enumerate(rows)
             if r["command"] == "0" and r["performed"] == "1"]
    out = period_cycles(rows, steps, 0, 0)
    assert [(c["cycle"], c["length"]) for c in out] == [("A", 3), ("B", 2), ("A", 3), (None, None)]
    assert [c["steps"] for c in out] == [10, 15, 10, 0] and out[3]["cost"] is None
    assert out[0]["cost"] == 5.5
