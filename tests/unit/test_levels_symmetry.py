"""Mirror symmetries of the quadruped: the pure maps, and that the physics obeys them."""
import itertools

import numpy as np
import pytest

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


def _sense(pos_h):
    return {"force_q": [[1, 0]] * 4, "pos_q": [[1, h] for h in pos_h], "force": [[3.0, 0.0]] * 4,
            "pos": [[0.02, 0.02 * h] for h in pos_h], "work": 0.1, "belly_contact": False,
            "motion": [0.0, 0.0, 0.0], "faults": []}


def test_locomotion_learns_mirror_images_only_while_intact():
    from dacs_bus.plugin import Judgement, LevelInputs

    def run(faults):
        lv = LocomotionLevel({"symmetry": "all", "state_features": "contact", "prune_equivalent": True}, seed=3)
        for t in range(2):
            sense = dict(_sense([1, 1, 1, -1]), faults=faults)
            lv.step(LevelInputs(tick=t, phase=0, sense=sense, command=0))
            lv.learn(Judgement(r_g=0.0, performed=True, verdicts=(True, False, False, False)))
        return lv.learner

    s_fb = mirror_state((1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, -1), "fb", "contact")
    assert run([]).visits(1, s_fb) > 0           # the mirrored state was learned for backward
    assert run([[0, "h"]]).visits(1, s_fb) == 0  # not once an actuator has failed


def test_parse_mirrors():
    assert parse_mirrors("none") == ()
    assert parse_mirrors("all") == ("lr", "fb", "rot")
    assert parse_mirrors(["fb", "lr", "fb"]) == ("fb", "lr")
    with pytest.raises(ValueError, match="symmetry"):
        parse_mirrors("diagonal")
    with pytest.raises(ValueError, match="symmetry"):
        LocomotionLevel({"symmetry": "all", "classifier": "art2a"}, seed=0)


def test_readapt_on_fault_once_per_change_and_resumes():
    from dacs_bus.plugin import Judgement, LevelInputs

    lv = LocomotionLevel({"readapt_on_fault": True, "state_features": "posture"}, seed=1)
    calls = []
    real = lv.learner.readapt
    lv.learner.readapt = lambda: (calls.append(1), real())
    for t, faults in enumerate([[], [], [[0, "h"]], [[0, "h"]], []]):
        lv.step(LevelInputs(tick=t, phase=0, sense=dict(_sense([1, 1, 1, -1]), faults=faults), command=0))
        lv.learn(Judgement(r_g=-1.0, verdicts=(False,) * 4))
        if t == 3:
            saved = lv.state_dict()
    assert len(calls) == 2                       # the failure, then the repair
    again = LocomotionLevel({"readapt_on_fault": True, "state_features": "posture"}, seed=1)
    again.load_state_dict(saved)
    assert again.faults == [[0, "h"]]            # a resumed level does not readapt again


def test_stall_explore_explores_afresh_after_k_ticks_without_a_step():
    from dacs_bus.plugin import Judgement, LevelInputs

    lv = LocomotionLevel({"stall_explore": 3, "state_features": "posture"}, seed=2)
    flags = []
    real = lv.learner.act
    lv.learner.act = lambda c, s, afresh=False: (flags.append(afresh), real(c, s, afresh=afresh))[1]
    performed = [False, False, False, False, False, True, False]
    for t, p in enumerate(performed):
        lv.step(LevelInputs(tick=t, phase=0, sense=_sense([1, 1, 1, -1]), command=0))
        lv.learn(Judgement(r_g=0.0 if p else -1.0, performed=p, verdicts=(p, False, False, False)))
    # transitions judged from tick 1 on; the action of tick t knows the judgements up to t-1:
    # 3 without a step by tick 3 (so tick 4 explores), reset by the step into tick 5 (from tick 6)
    assert flags == [False, False, False, False, True, True, False]


def test_mask_faulty_hides_a_failed_actuators_position():
    lv = LocomotionLevel({"mask_faulty": True, "state_features": "posture"}, seed=0)
    intact = _sense([1, -1, 1, -1])
    assert lv.classify(intact) == (1, 1, 1, -1, 1, 1, 1, -1)
    for h in (1, -1):   # leg1's horizontal actuator failed: its position no longer tells states apart
        crippled = dict(_sense([1, h, 1, -1]), faults=[[1, "h"]])
        assert lv.classify(crippled) == (1, 1, 1, 1, 1, 1, 1, -1)
    plain = LocomotionLevel({"state_features": "posture"}, seed=0)
    assert plain.classify(dict(_sense([1, -1, 1, -1]), faults=[[1, "h"]])) == (1, 1, 1, -1, 1, 1, 1, -1)


def test_frozen_acts_greedily_and_learns_nothing():
    from dacs_bus.plugin import Judgement, LevelInputs

    lv = LocomotionLevel({"frozen": True, "stall_explore": 1, "state_features": "posture",
                          "shaping": 1.0}, seed=2)
    before = lv.learner.state_dict()
    for t in range(6):
        s = lv.step(LevelInputs(tick=t, phase=0, sense=_sense([1, 1, 1, -1]), command=t % 2))
        assert s.action == list(decode_action(lv.learner.greedy(t % 2, lv.classify(_sense([1, 1, 1, -1])))))
        row = lv.learn(Judgement(r_g=-1.0, performed=False, verdicts=(False,) * 4))
    assert lv.learner.state_dict() == before and row["r_t"] == -2.0   # accounted, not learned


@pytest.mark.parametrize("params, match", [
    ({"frozen": 1}, "frozen: expected true or false"),
    ({"mask_faulty": True, "state_features": "contact"}, "mask_faulty needs state_features = 'posture'"),
    ({"stall_explore": -1}, "stall_explore: expected an int >= 0"),
    ({"stall_explore": 2.5}, "stall_explore: expected an int >= 0"),
    ({"stall_explore": 5, "learner_kind": "td"}, "stall_explore needs"),
    ({"shaping": 1.0, "learn_all_commands": False}, "shaping needs"),
])
def test_bad_learning_options_are_named(params, match):
    with pytest.raises(ValueError, match=match):
        LocomotionLevel(params, seed=0)
