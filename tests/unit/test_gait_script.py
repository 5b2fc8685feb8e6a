"""The scripted-gait baseline level (services/levels/gait_script.py) and its deployment."""
import tomllib
from pathlib import Path

import pytest

from dacs_bus.plugin import Judgement, LevelInputs
from dacs_bus.readings import Readings
from services.levels.gait_script import GaitScriptLevel

ROOT = Path(__file__).resolve().parents[2]
GAITS = {"forward": [[2, 1, 2, 1], [3, 4, 3, 4]], "backward": [[1, 1, 1, 1]], "left": [[3, 3, 4, 4]],
         "right": [[4, 4, 3, 3]]}


def sense(work=0.1, belly=False):
    return Readings(work=work, belly_contact=belly, force_q=((1, 0),) * 4, pos_q=((1, 1), (1, -1), (-1, 1), (-1, -1)))


def test_plays_each_commands_cycle_and_costs_it_like_locomotion():
    lv = GaitScriptLevel({"gaits": GAITS, "difficult_work_j": 0.35}, seed=0)
    cmds = [0, 0, 0, 2, 2, 0]
    acts, rows = [], []
    for t, c in enumerate(cmds):
        out = lv.step(LevelInputs(tick=t, phase=0, sense=sense(work=0.5 if t == 2 else 0.1), command=c))
        acts.append(out.action)
        rows.append(lv.learn(Judgement(r_g=0.0 if t == 2 else -1.0, performed=t == 2, verdicts=(False,) * 4)))
    # forward's cycle from frame 0, left's, then forward again from frame 0
    assert acts == [[2, 1, 2, 1], [3, 4, 3, 4], [2, 1, 2, 1], [3, 3, 4, 4], [3, 3, 4, 4], [2, 1, 2, 1]]
    assert rows[0] == {}                                           # no transition into tick 0
    assert rows[1]["judged"] == 0 and rows[1]["r_t"] == -2.0       # r_e -1 (easy) + r_g -1
    assert rows[2]["r_t"] == -2.0 and rows[2]["performed"]         # r_e -2 (difficult) + r_g 0
    assert rows[2]["progress"].startswith("fwd 4.0")               # the step's cost: 2 + 2
    assert rows[3]["judged"] == 0                                  # the transition was made under forward
    out = lv.step(LevelInputs(tick=6, phase=0, sense=sense(belly=True), command=1))
    assert out.report == -5.0                                      # r_e + r_s up to the drive


def test_resumes_where_it_was():
    a = GaitScriptLevel({"gaits": GAITS}, seed=0)
    for t in range(3):
        a.step(LevelInputs(tick=t, phase=0, sense=sense(), command=0))
        a.learn(Judgement(r_g=-1.0, verdicts=(False,) * 4))
    b = GaitScriptLevel({"gaits": GAITS}, seed=0)
    b.load_state_dict(a.state_dict())
    i = LevelInputs(tick=3, phase=0, sense=sense(), command=0)
    assert a.step(i).action == b.step(i).action == [3, 4, 3, 4]


@pytest.mark.parametrize("gaits, match", [
    (None, "gaits: expected a table"),
    ({"forward": [[0, 0, 0, 0]]}, "gaits: expected a table"),
    ({**GAITS, "left": [[0, 0, 9, 0]]}, r"gaits.left\[0\]: expected 4 ints in 0..4"),
])
def test_bad_gaits_are_named(gaits, match):
    with pytest.raises(ValueError, match=match):
        GaitScriptLevel({"gaits": gaits}, seed=0)


def test_the_deployment_walks_the_worlds_scripted_trots(tmp_path):
    from deploy.run.deployment import load_deployment
    from deploy.run.inproc import run_inproc
    from deploy.reports.analysis import analyse
    from world.scripted_gaits import GAITS as WORLD_GAITS

    path = ROOT / "deploy" / "scripted_gaits.toml"
    level = tomllib.loads(path.read_text())["robots"][0]["levels"][0]
    assert level["params"]["gaits"] == WORLD_GAITS                 # the same data, not a drifted copy
    dep = load_deployment(path).with_overrides(ticks=1600)
    run_inproc(dep, tmp_path)
    gaits = analyse(dep, tmp_path)["phases"]["intact"]["gaits"]
    # one period of 200 ticks per gait: a trot makes a 2 cm step in about a tick, costing
    # 2-6 (it works hard: r_e -2); the last 20% of the phase is the right turn's
    assert all(g["steps"] > 40 and 2.0 <= g["final_cost_per_step"] <= 6.0 for g in gaits.values())
    assert gaits["right"]["late_progress_per_100_ticks"] > 300      # degrees
