"""The plugin harness (dacs_bus/harness.py): a plugin driven tick by tick by a
scripted stream of inputs, through the same stepper as the runners, no bus, no physics."""
import re
import subprocess
import sys

import pytest

from dacs_bus import harness
from dacs_bus.codec import Cmd
from dacs_bus.harness import PluginHarness
from dacs_bus.plugin import Judgement
from dacs_bus.readings import Motion, Readings
from services.levels.gait_drive import MODES, GaitDriveLevel
from services.levels.gait_script import GaitScriptLevel

FWD, BACK, LEFT, RIGHT = range(4)
GAITS = {"forward": [[2, 1, 2, 1], [3, 4, 3, 4]], "backward": [[1, 1, 1, 1]], "left": [[3, 3, 4, 4]],
         "right": [[4, 4, 3, 3]]}


def moving(forward=0.0, yaw=0.0, **kw):
    return Readings(motion=Motion(forward=forward, yaw=yaw), **kw)


def drive(**params):
    return PluginHarness(GaitDriveLevel({"order": ["forward"], **params}, seed=0))


def test_the_module_example_runs():
    example = re.search(r"::\n\n((?:    .*\n|\n)+)", harness.__doc__).group(1)
    exec(compile("\n".join(line[4:] for line in example.splitlines()), "harness example", "exec"), {})


def test_drive_performs_a_forward_step_at_the_tick_the_sum_crosses_the_minimum():
    h = drive()  # forward_min_m 0.02
    outs = [h.step(moving(0.01)) for _ in range(3)]
    # tick 0's motion came before any command; ticks 1 and 2 sum 0.02 m
    assert [o.performed_below for o in outs] == [False, False, True]
    assert [o.r_g_below for o in outs] == [0.0, -1.0, 0.0]
    assert [h.rows[t]["judged"] for t in range(3)] == [-1, FWD, FWD]
    assert outs[2].verdicts_below == (True, False, False, False)
    cmd = h.sent[2].down  # what the level below gets: cmd(2), its command for tick 3 and the judgement of 2
    assert isinstance(cmd, Cmd) and cmd.tick == 2 and cmd.command == FWD and cmd.performed
    assert cmd.verdicts == [True, False, False, False] and h.sent[2].report.cost == 0.0
    # the sums restart after the step: two more ticks for the next
    assert [h.step(moving(0.01)).performed_below for _ in range(2)] == [False, True]


def test_drive_step_needs_the_sum_not_any_single_tick():
    h = drive()
    performed = [h.step(moving(0.007)).performed_below for _ in range(4)]
    assert performed == [False, False, False, True]  # 0.007 + 0.007 + 0.007 >= 0.02 at tick 3
    h = drive()
    rocking = [0.0, 0.03, -0.03, 0.03, -0.03, 0.03]  # rocking back and forth earns one step, not three
    assert sum(h.step(moving(dx)).performed_below for dx in rocking) == 1


def test_drive_judges_against_the_faulty_thresholds_while_a_leg_has_failed():
    h = drive(step={"yaw_tol_rad": 0.05}, faulty={"yaw_tol_rad": 0.2})
    veering = [moving(0.011, 0.04, faults=((0, "h"),)) for _ in range(3)]
    assert [o.performed_below for o in (h.step(r) for r in veering)] == [False, False, True]
    h = drive(step={"yaw_tol_rad": 0.05}, faulty={"yaw_tol_rad": 0.2})
    assert not any(h.step(moving(0.011, 0.04)).performed_below for _ in range(3))  # intact: it veered too far


def test_a_bottom_level_with_commands_reports_and_judgements():
    h = PluginHarness(GaitScriptLevel({"gaits": GAITS}, seed=0), above=True)
    out = h.step(Readings())
    assert out.action == [2, 1, 2, 1] and h.sent[0].down.action == [2, 1, 2, 1]
    assert h.learn(Judgement(r_g=-1.0))["judged"] == -1  # no transition into tick 0 to learn
    h.step(Readings(), command="forward")
    row = h.learn(Cmd(tick=1, command=LEFT, r_g=0.0, performed=True, verdicts=[True, False, False, False]))
    assert row["judged"] == FWD and row["performed"] and row["r_g"] == 0.0
    out = h.step(Readings(), command=LEFT)
    assert out.action == [3, 3, 4, 4] and h.rows[-1] == row
    assert h.learn()["judged"] == -1  # the above skipped the tick: no judgement, the step's row


def test_the_harness_refuses_inputs_the_lockstep_never_gives():
    h = PluginHarness(GaitScriptLevel({"gaits": GAITS}, seed=0), above=True)
    with pytest.raises(ValueError, match="tick 0: no command is in force yet"):
        h.step(Readings(), command=FWD)
    h.step(Readings())
    with pytest.raises(RuntimeError, match="tick 0 is not learned yet"):
        h.step(Readings(), command=FWD)
    h.learn()
    with pytest.raises(ValueError, match="tick 1: give the command in force"):
        h.step(Readings())
    with pytest.raises(ValueError, match="a bottom level gets no report"):
        h.step(Readings(), command=FWD, report_below=-1.0)
    with pytest.raises(ValueError, match="command 'sideways'"):
        h.step(Readings(), command="sideways")
    with pytest.raises(ValueError, match="readings field 'motion'"):
        h.step(dict(Readings().to_wire(), motion=[0.0]), command=FWD)
    d = drive()
    with pytest.raises(ValueError, match="the top level gets no command"):
        d.step(Readings(), command=FWD)
    with pytest.raises(RuntimeError, match="the top level learns at once"):
        d.learn()
    with pytest.raises(ValueError, match="bottom level"):
        PluginHarness(GaitDriveLevel({}, seed=0), below=False)


def test_run_plays_a_list_of_ticks_as_step_and_learn_do():
    events = [{"sense": moving(0.01)}] + [{"sense": moving(0.01), "command": c,
                                            "judgement": Judgement(r_g=-1.0, verdicts=(False,) * 4), "phase": t // 3}
                                           for t, c in enumerate([FWD, FWD, LEFT, LEFT, BACK], start=1)]
    a = PluginHarness(GaitScriptLevel({"gaits": GAITS}, seed=0), above=True)
    ran = a.run([dict(e, judgement=e.get("judgement")) for e in events])
    b = PluginHarness(GaitScriptLevel({"gaits": GAITS}, seed=0), above=True)
    for e in events:
        b.step(e["sense"], e.get("command"), phase=e.get("phase"))
        b.learn(e.get("judgement"))
    assert [r for _, r in ran] == b.rows and [o.action for o, _ in ran] == [s.outputs.action for s in b.sent]
    assert [s.phase for s in a.sent] == [0, 0, 0, 1, 1, 1]
    with pytest.raises(ValueError, match=r"events\[0\]: expected 'sense'"):
        a.run([{"readings": Readings()}])


def test_two_levels_chained_by_their_messages():
    """The drive's cmd(t) is the bottom's judgement of t and its command at t+1, as on the bus."""
    top = drive()
    bottom = PluginHarness(GaitScriptLevel({"gaits": GAITS}, seed=0), above=True)
    cmd, report = None, None
    for t in range(4):
        sense = moving(0.012)
        bottom.step(sense, None if cmd is None else cmd.command)
        top.step(sense, report_below=report)
        cmd, report = top.sent[-1].down, bottom.sent[-1].report.cost
        bottom.learn(cmd)
    assert [r["performed"] for r in bottom.rows[1:]] == [False, True, False]
    assert top.rows[-1]["report_below"] == bottom.sent[-2].report.cost


def test_the_harness_needs_neither_zenoh_nor_pybullet():
    code = ("import sys; from dacs_bus.harness import PluginHarness; import services.levels.gait_drive, "
            "services.levels.gait_script; print(sorted(m for m in ('zenoh', 'pybullet') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stderr
    assert MODES == GaitDriveLevel.actions
