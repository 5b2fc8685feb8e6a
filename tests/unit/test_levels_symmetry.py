"""Mirror symmetries of the quadruped: the pure maps, and that the physics obeys them."""
import itertools
import re

import numpy as np
import pytest

from dacs_bus.plugin import Judgement, LevelInputs
from dacs_bus.readings import Readings
from services.abm.actions import decode_action, encode_action
from services.levels.locomotion import LocomotionLevel
from services.levels.symmetry import (FEATURE_LAYOUTS, MIRRORS, mirror_action, mirror_mode, mirror_state,
                                      mirror_verdicts, parse_mirrors)
from world import Simulation
from world.scripted_gaits import GAITS

MODES = ("forward", "backward", "left", "right")


@pytest.mark.parametrize("m", sorted(MIRRORS))
def test_each_mirror_is_an_involution(m):
    for u in range(625):
        assert mirror_action(mirror_action(u, m), m) == u
    rng = np.random.default_rng(0)
    for layout, signed in FEATURE_LAYOUTS.items():
        n = 1 + max(signed)
        for _ in range(50):
            s = tuple(int(x) for x in rng.choice([-1, 0, 1], size=4 * n))
            assert mirror_state(mirror_state(s, m, layout), m, layout) == s
    for v in itertools.product([False, True], repeat=4):
        assert mirror_verdicts(mirror_verdicts(v, m), m) == v


def test_lr_then_fb_is_the_half_turn():
    for u in range(625):
        assert mirror_action(mirror_action(u, "lr"), "fb") == mirror_action(u, "rot")
    s = (1, -1, 1, 0, 1, -1, 1, 1, 1, 0, -1, -1)
    assert mirror_state(mirror_state(s, "lr", "contact"), "fb", "contact") == mirror_state(s, "rot", "contact")
    assert [mirror_mode(mirror_mode(k, "lr"), "fb") for k in range(4)] == [mirror_mode(k, "rot") for k in range(4)]


def test_worked_example():
    # legs (FR, FL, RL, RR) = (h_ex, hold, v_rt, h_rt): front-back mirror puts RR's
    # h_rt on FR as h_ex, RL's v_rt on FL, FL's hold on RL, FR's h_ex on RR as h_rt
    u = encode_action((3, 0, 2, 4))
    assert decode_action(mirror_action(u, "fb")) == (3, 2, 0, 4)
    assert decode_action(mirror_action(u, "lr")) == (0, 3, 4, 2)
    # contact layout per leg (force_v, pos_v, pos_h): fb flips pos_h and permutes
    s = (1, 1, 1, 0, -1, -1, 1, 1, -1, 1, 1, 1)
    assert mirror_state(s, "fb", "contact") == (1, 1, -1, 1, 1, 1, 0, -1, 1, 1, 1, -1)
    assert mirror_verdicts((True, False, False, True), "fb") == (False, True, True, False)
    assert mirror_verdicts((True, False, False, True), "lr") == (True, False, True, False)


def test_scripted_gaits_map_onto_each_other():
    # the front-back mirror of the forward trot is exactly the backward trot
    fb = [decode_action(mirror_action(encode_action(a), "fb")) for a in GAITS["forward"]]
    assert fb == [tuple(a) for a in GAITS["backward"]]


def _cycle_motion(sim, actions, n=3):
    sim.reset()
    motion = [sim.step({"r0": actions[t % 4]})["r0"]["motion"] for t in range(4 * (n + 1))]
    return np.asarray(motion[4:]).reshape(-1, 4, 3).sum(axis=1).mean(axis=0)  # after a start-up cycle


@pytest.mark.parametrize("gait", MODES)
@pytest.mark.parametrize("m", sorted(MIRRORS))
def test_physics_obeys_the_mirrors(gait, m):
    """The mirrored gait moves the body as the mirror predicts: dx flips with the
    front-back reflection, the yaw with either reflection alone."""
    perm, flip, _ = MIRRORS[m]
    with Simulation() as sim:
        dx, _, dyaw = _cycle_motion(sim, GAITS[gait])
        mirrored = [list(decode_action(mirror_action(encode_action(a), m))) for a in GAITS[gait]]
        mdx, _, mdyaw = _cycle_motion(sim, mirrored)
    sx = -1.0 if flip else 1.0
    sy = 1.0 if m == "rot" else -1.0
    # the turns drift up to ~1.2 cm a cycle forward or back, and the drift need not flip
    # (measured: the left turn and its 180-degree rotation both -1.2 cm a cycle)
    assert mdx == pytest.approx(sx * dx, abs=0.03), (dx, mdx)
    assert mdyaw == pytest.approx(sy * dyaw, abs=0.08), (dyaw, mdyaw)


def _sense(pos_h, faults=()):
    return Readings(force_q=((1, 0),) * 4, pos_q=tuple((1, h) for h in pos_h), force=((3.0, 0.0),) * 4,
                    pos=tuple((0.02, 0.02 * h) for h in pos_h), work=0.1, belly_contact=False, faults=tuple(faults))


def _judged(verdicts, commanded=0):
    """A judgement as the drive sends it: a verdict and an r_g (Eq. 15) for every mode."""
    goals = tuple(0.0 if v else -1.0 for v in verdicts)
    return Judgement(r_g=goals[commanded], performed=verdicts[commanded], verdicts=tuple(verdicts), goals=goals)


def test_locomotion_learns_mirror_images_only_while_intact():
    def run(faults, symmetry="all"):
        lv = LocomotionLevel({"symmetry": symmetry, "state_features": "contact", "mask_faulty": False}, seed=3)
        for t in range(2):
            lv.step(LevelInputs(tick=t, phase=0, sense=_sense([1, 1, 1, -1], faults), command=0))
            lv.learn(_judged((True, False, False, False)))
        return lv.abm.learner

    s = (1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, -1)
    s_fb = mirror_state(s, "fb", "contact")
    assert run([]).visits(0, s) > 0                      # the transition itself, for forward
    assert run([]).visits(1, s_fb) > 0                   # the mirrored state was learned for backward
    assert run([], symmetry="none").visits(1, s_fb) == 0  # only by the mirror
    assert run([(0, "h")]).visits(1, s_fb) == 0          # not once an actuator has failed


def test_parse_mirrors():
    assert parse_mirrors("none") == ()
    assert parse_mirrors("all") == ("lr", "fb", "rot")
    assert parse_mirrors(["fb", "lr", "fb"]) == ("fb", "lr")
    with pytest.raises(ValueError, match="symmetry"):
        parse_mirrors("diagonal")
    with pytest.raises(ValueError, match="symmetry"):
        LocomotionLevel({"symmetry": "all", "classifier": "art2a", "prune_equivalent": False,
                         "prune_faulty": False}, seed=0)


def test_readapt_on_fault_once_per_change_and_resumes():
    def counting(lv):
        calls = []
        real = lv.abm.learner.readapt
        lv.abm.learner.readapt = lambda: (calls.append(1), real())
        return calls

    params = {"readapt_on_fault": True, "state_features": "posture", "prune_equivalent": True}
    lv = LocomotionLevel(params, seed=1)
    calls = counting(lv)
    for t, faults in enumerate([[], [], [(0, "h")], [(0, "h")], []]):
        lv.step(LevelInputs(tick=t, phase=0, sense=_sense([1, 1, 1, -1], faults), command=0))
        lv.learn(_judged((False,) * 4))
        if t == 3:
            saved = lv.state_dict()
    assert len(calls) == 2                       # the failure, then the repair
    again = LocomotionLevel(params, seed=1)
    again.load_state_dict(saved)
    assert again.abm.faults == [[0, "h"]]
    calls = counting(again)
    again.step(LevelInputs(tick=4, phase=0, sense=_sense([1, 1, 1, -1], [(0, "h")]), command=0))
    assert calls == []                           # a resumed level does not readapt again
    again.learn(_judged((False,) * 4))
    again.step(LevelInputs(tick=5, phase=0, sense=_sense([1, 1, 1, -1]), command=0))
    assert len(calls) == 1                       # but does at the repair
    off = LocomotionLevel(dict(params, readapt_on_fault=False), seed=1)
    calls = counting(off)
    off.step(LevelInputs(tick=0, phase=0, sense=_sense([1, 1, 1, -1], [(0, "h")]), command=0))
    assert calls == [] and off.abm.faults == [[0, "h"]]  # readapt_on_fault off: the fault is noted only


@pytest.mark.parametrize("learner_kind", ["td", "hybrid"])
def test_locomotion_steps_without_pruning(learner_kind):
    lv = LocomotionLevel({"prune_equivalent": False, "prune_faulty": False, "learner_kind": learner_kind}, seed=0)
    for t in range(3):
        out = lv.step(LevelInputs(tick=t, phase=0, sense=_sense([1, 1, 1, -1]), command=0))
        lv.learn(_judged((False,) * 4))
    assert len(out.action) == 4 and lv.abm.learner.visits(0, lv.classify(_sense([1, 1, 1, -1]))) == 2


def test_mask_faulty_hides_a_failed_actuators_position():
    lv = LocomotionLevel({"mask_faulty": True, "state_features": "posture"}, seed=0)
    intact = _sense([1, -1, 1, -1])
    assert lv.classify(intact) == (1, 1, 1, -1, 1, 1, 1, -1)
    for h in (1, -1):   # leg1's horizontal actuator failed: its position no longer tells states apart
        crippled = _sense([1, h, 1, -1], [(1, "h")])
        assert lv.classify(crippled) == (1, 1, 1, 1, 1, 1, 1, -1)
    plain = LocomotionLevel({"mask_faulty": False}, seed=0)
    assert plain.classify(_sense([1, -1, 1, -1], [(1, "h")])) == (1, 1, 1, -1, 1, 1, 1, -1)


def test_frozen_acts_greedily_and_learns_nothing():
    params = {"state_features": "posture", "prune_equivalent": True, "shaping": 1.0}
    lv = LocomotionLevel(dict(params, frozen=True), seed=2)
    before = lv.abm.learner.state_dict()
    j = Judgement(r_g=-1.0, performed=False, verdicts=(False,) * 4, goals=(-1.0,) * 4,
                  potentials=((0.0, 0.5),) * 4)
    for t in range(6):
        s = lv.step(LevelInputs(tick=t, phase=0, sense=_sense([1, 1, 1, -1]), command=t % 2))
        assert s.action == list(decode_action(lv.abm.learner.greedy(t % 2, lv.classify(_sense([1, 1, 1, -1])))))
        row = lv.learn(j)
    assert lv.abm.learner.state_dict() == before and row["r_t"] == -2.0   # accounted (unshaped), not learned
    live = LocomotionLevel(params, seed=2)
    for t in range(2):
        live.step(LevelInputs(tick=t, phase=0, sense=_sense([1, 1, 1, -1]), command=0))
        live.learn(j)
    assert live.abm.learner.state_dict() != before                       # the same, not frozen, learns


@pytest.mark.parametrize("params, match", [
    ({"frozen": 1}, "frozen: expected true or false"),
    ({"readapt_on_fault": "yes"}, "readapt_on_fault: expected true or false"),
    ({"mask_faulty": True, "state_features": "contact"}, "mask_faulty: needs state_features = 'posture'"),
    ({"prune_equivalent": True, "classifier": "art2a"}, "prune_equivalent: needs classifier = 'ideal'"),
    ({"symmetry": "fb", "learn_all_commands": False}, "symmetry: needs classifier = 'ideal' and learn_all_commands"),
    ({"symmetry": "diagonal"}, "symmetry"),
    ({"shaping": -1.0}, "shaping: expected a number >= 0"),
    ({"state_features": "raw"}, "state_features: expected one of"),
])
def test_bad_learning_options_are_named(params, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        LocomotionLevel(params, seed=0)
