"""Progress shaping: potentials from the drive's own bookkeeping, telescoping over a step."""
import pytest

from services.levels.gait_drive import GaitDriveLevel
from services.levels.shaping import ProgressShaping

LEFT = 2

NONE = (False, False, False, False)


def test_shaping_terms_of_a_forward_step():
    sh = ProgressShaping(weight=1.0, gamma=0.9)
    # 1 cm forward: forward's potential 0 -> 0.5, backward's 0 -> -0.5 (a debt)
    f, b, left, right = sh.transition((0.01, 0.0, 0.0), False, NONE, switched=False)
    assert f == pytest.approx(0.9 * 0.5) and b == pytest.approx(0.9 * -0.5)
    assert left == right == 0.0
    # 1 cm more: the drive performs forward; the step's potential ends at 0 (Eq. 6)
    f2, b2, _, _ = sh.transition((0.01, 0.0, 0.0), False, (True, False, False, False), switched=False)
    assert f2 == pytest.approx(-0.5)
    assert b2 == pytest.approx(0.9 * -1.0 + 0.5)
    assert sh.potentials()[0] == 0.0
    # discounted sum over the step: -Phi at its start (0) plus the gamma terms' remainder
    assert f + 0.9 * f2 == pytest.approx(0.0)


def test_shaping_follows_the_drive_and_its_switches():
    drive, sh = GaitDriveLevel({}, seed=0), ProgressShaping(2.0, 0.95)
    motions = [(0.015, 0.0, 0.01), (0.015, 0.0, 0.0), (-0.01, 0.0, 0.06), (0.0, 0.0, 0.03)]
    for i, m in enumerate(motions):
        v = drive.judge_transition(m, False)
        sh.transition(m, False, v, switched=(i == 1))
        if i == 1:
            drive.reset_progress()
        assert sh.judge.acc == drive.acc
    # the drive performed a mode the replay did not (other thresholds): it restarts here too
    sh.transition((0.0, 0.0, 0.0), False, (False, False, True, False), switched=False)
    assert sh.judge.acc[2] == [0.0, 0.0]


def test_shaping_replays_the_drives_faulty_thresholds():
    th = {"faulty": {"yaw_min_rad": 0.1}}
    drive, sh = GaitDriveLevel(th, seed=0), ProgressShaping(1.0, 0.9, th)
    m = (0.0, 0.0, 0.06)  # 0.06 rad left: a step for the intact body, 60% of one for a lame one
    v = drive.judge_transition(m, False, faulty=True)
    f = sh.transition(m, False, v, switched=False, faulty=True)
    assert not v[LEFT] and f[LEFT] == pytest.approx(0.9 * 0.6) and sh.judge.acc == drive.acc


def test_shaping_rejects_negative_weight():
    with pytest.raises(ValueError, match="shaping"):
        ProgressShaping(-1.0, 0.9)
