"""The one lockstep (dacs_bus/stepper.py) fed by messages, as the bus runtime feeds it:
what a tick waits for, the skipped-tick rules, rejected inputs, the phase faults."""
import pytest

from dacs_bus.codec import Act, Cmd, Report, Sense
from dacs_bus.level_core import LevelCore
from dacs_bus.lockstep import faults_at
from dacs_bus.plugin import LevelInputs, LevelOutputs, LevelPlugin
from dacs_bus.readings import Readings
from dacs_bus.stepper import Learned, LevelStepper, Stepped, judgement_of

WIRE = Readings().to_wire()


class Echo(LevelPlugin):
    """A middle level: sends down its command + 10, reports its tick, logs what it got."""
    commands = ("a", "b", "c")
    actions = ("x",) * 20

    def __init__(self, params=None, seed=0):
        super().__init__(params or {}, seed)
        self.got, self.judged = [], []

    def step(self, inputs: LevelInputs) -> LevelOutputs:
        if inputs.sense.fallen:
            raise ValueError("cannot use a fallen body")
        self.got.append((inputs.tick, inputs.command, inputs.report_below))
        return LevelOutputs(action=10 + (inputs.command or 0), r_g_below=-1.0, performed_below=False,
                            verdicts_below=(False, True), goals_below=(-1.0, 0.0),
                            potentials_below=((0.5, 0.25), (1.0, 1.5)), report=float(inputs.tick))

    def learn(self, judgement):
        self.judged.append(judgement)
        return {}


def middle(reject=False):
    plugin = Echo()
    return plugin, LevelStepper(LevelCore(plugin, "r0", "mid", None), above="top", below="low",
                                reject_inputs=reject)


def sense(t, **kw):
    return Sense(tick=t, robot="r0", phase=0, readings=dict(WIRE, **kw))


def cmd(t, command):
    return Cmd(tick=t, command=command, r_g=-1.0, performed=False, verdicts=[False, False, True],
               goals=[-1.0, -1.0, 0.0], potentials=[[0.0, 0.1], [0.0, 0.2], [0.0, 0.3]])


def test_a_tick_waits_for_sense_command_and_report_then_for_its_judgement():
    plugin, st = middle()
    assert st.needs(0) == [("sense", 0)] and st.needs(5) == [("sense", 5), ("cmd", 4), ("report", 4)]
    assert st.missing() is None and st.advance() is None
    st.put(sense(0))
    s0 = st.advance()  # tick 0 needs only its sense
    assert isinstance(s0, Stepped) and isinstance(s0.down, Cmd) and s0.down.command == 10
    assert s0.down.goals == [-1.0, 0.0] and s0.down.potentials == [[0.5, 0.25], [1.0, 1.5]]
    assert s0.report == Report(tick=0, cost=0.0)
    assert st.missing() == [("cmd", 0)] and st.advance() is None
    st.put(cmd(0, 2))
    learned = st.advance()
    assert isinstance(learned, Learned) and learned.judgement == judgement_of(cmd(0, 2))
    assert learned.judgement.goals == (-1.0, -1.0, 0.0) and learned.judgement.potentials[2] == (0.0, 0.3)
    st.put(sense(1))
    assert st.missing() == [("report", 0)]  # cmd(0) carried the command in force at 1
    st.put(Report(tick=0, cost=-2.5))
    assert st.advance().down.command == 12 and plugin.got[-1] == (1, 2, -2.5)
    assert not st.put(sense(0))  # a tick done is dropped


def test_the_above_skipping_a_tick():
    plugin, st = middle()
    st.put(sense(0))
    st.advance()
    st.put(cmd(1, 1))  # no cmd(0): the above skipped tick 0 (it restarted)
    assert isinstance(st.advance(), Learned) and plugin.judged == [None]  # learned without a judgement
    st.put(sense(1))
    st.put(Report(tick=0, cost=0.0))
    st.advance()
    assert plugin.got[-1][1] == 1  # the command of its next cmd
    assert st.advance().judgement.verdicts == (False, False, True)  # cmd(1) judges tick 1


def test_an_overdue_report_is_the_runtimes_call():
    plugin, st = middle()
    st.put(sense(0))
    st.advance()
    st.put(cmd(0, 0))
    st.advance()
    st.put(sense(1))
    assert st.advance() is None
    assert st.advance(without_report=True).tick == 1 and plugin.got[-1] == (1, 0, None)


def test_invalid_inputs_raise_or_hold_the_lockstep():
    _, st = middle()
    st.put(sense(0, motion=[0.0]))
    with pytest.raises(ValueError, match="readings field 'motion'"):
        st.advance()
    plugin, st = middle(reject=True)
    st.put(sense(0))
    st.advance()
    st.put(cmd(0, 1))
    st.advance()
    for t, bad in ((1, {"motion": [0.0]}), (2, {"fallen": True})):
        st.put(sense(t, **bad))
        st.put(Report(tick=t - 1, cost=0.0))
        held = st.advance()
        assert held.rejected and held.down.command == 10  # the last command goes on
        st.put(cmd(t, 1))
        assert st.advance().row == {}
    assert "invalid readings of tick 1" in st.sent[0].rejected
    assert "plugin rejected the inputs of tick 2: ValueError: cannot use a fallen body" in st.sent[1].rejected
    assert [g[0] for g in plugin.got] == [0]


def test_the_bottom_sends_acts_and_holds_on_rejected_readings():
    class Low(LevelPlugin):
        commands, bottom = ("a",), True

        def step(self, inputs):
            return LevelOutputs(action=(1, 2, 3, 4))

    st = LevelStepper(LevelCore(Low({}, 0), "r0", "low", None), above="mid", reject_inputs=True)
    st.put(sense(0))
    assert st.advance().down == Act(tick=0, robot="r0", action=[1, 2, 3, 4])
    st.put(cmd(0, 0))
    st.advance()
    st.put(sense(1, pose=[0.0]))
    st.put(cmd(0, 0))
    assert st.advance().down.action == [0, 0, 0, 0]
    with pytest.raises(ValueError, match="bottom"):
        LevelStepper(LevelCore(Low({}, 0), "r0", "low", None), above="mid", below="x")


class _Phase:
    def __init__(self, ticks, faults):
        self.ticks, self.faults = ticks, faults


def test_faults_come_at_the_first_tick_of_their_phase():
    phases = [_Phase(3, [{"leg": 0}]), _Phase(2, []), _Phase(4, [{"leg": 1}, {"leg": 2}])]
    assert [faults_at(phases, t) for t in range(10)] == [
        [{"leg": 0}], [], [], [], [], [{"leg": 1}, {"leg": 2}], [], [], [], []]
