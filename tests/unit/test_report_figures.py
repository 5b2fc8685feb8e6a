"""Reports as plugins (deploy.reports.plugin) and the gait figure drawn from frames."""
import math
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from deploy.run.deployment import DeploymentError, load_deployment
from deploy.reports.paper import PaperReport, gait_figure
from deploy.reports.plugin import Report, ReportError, build_report, load_report

# the scripted forward trot (world.scripted_gaits): diagonal pairs lift, swing, land, push
UP, DOWN, FRONT, BACK = -0.02, 0.02, 0.02, -0.02


def _frame(tick, action, pos, loaded, faults=(), dx=0.02, dyaw=0.0, image=None):
    return {"tick": tick, "action": action, "r_e": -1.0, "r_g": 0.0, "r_s": 0.0, "dx": dx, "dy": 0.0,
            "dyaw": dyaw, "pos": [list(p) for p in pos], "force": [[4.0 if x else 0.0, 0.0] for x in loaded],
            "faults": [list(f) for f in faults], "belly": False, "pre_image": image}


def _frames(image=None):
    """The scripted forward trot's cycle from the start pose (legs 0, 2 rear, 1, 3 front,
    all down), leg0's horizontal actuator failed."""
    V_EX, V_RT, H_EX, H_RT = 1, 2, 3, 4
    cyc = [([V_RT, V_EX, V_RT, V_EX], [(DOWN, BACK), (DOWN, FRONT), (DOWN, BACK), (DOWN, FRONT)], [1, 1, 1, 1], 0.0),
           ([H_EX, H_RT, H_EX, H_RT], [(UP, BACK), (DOWN, FRONT), (UP, BACK), (DOWN, FRONT)], [0, 1, 0, 1], 0.043),
           ([V_EX, V_RT, V_EX, V_RT], [(UP, FRONT), (DOWN, BACK), (UP, FRONT), (DOWN, BACK)], [0, 1, 0, 1], 0.0),
           ([H_RT, H_EX, H_RT, H_EX], [(DOWN, FRONT), (UP, BACK), (DOWN, FRONT), (UP, BACK)], [1, 0, 1, 0], 0.041)]
    return [_frame(10 + i, a, pos, loaded, faults=[(0, "h")], dx=dx, dyaw=math.radians(-2 * (i % 2)), image=image)
            for i, (a, pos, loaded, dx) in enumerate(cyc)]


def test_gait_figure_from_scripted_frames(tmp_path):
    path = tmp_path / "gait_forward_intact.png"
    gait_figure(_frames(), path, "scripted forward gait")
    img = mpimg.imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 600
    # the loaded feet are drawn in their legs' colours: red (leg0), green (leg1), blue (leg2), yellow (leg3)
    rgb = (img[:, :, :3] * 255).astype(int)
    for colour in ((0xd9, 0x33, 0x33), (0x33, 0xa6, 0x33), (0x33, 0x59, 0xe6), (0xe6, 0xbf, 0x1a)):
        assert (np.abs(rgb - colour).sum(axis=2) < 20).sum() > 50, colour


def test_gait_figure_with_rendered_views(tmp_path):
    image = np.full((160, 320, 3), 200, np.uint8)
    path = tmp_path / "g.png"
    gait_figure(_frames(image), path, "with views")
    without = tmp_path / "h.png"
    gait_figure(_frames(), without, "without")
    assert mpimg.imread(path).shape[0] > mpimg.imread(without).shape[0]   # a row of views more


def test_paper_is_an_installed_report_kind():
    assert load_report("paper") is PaperReport and issubclass(PaperReport, Report)
    with pytest.raises(ReportError, match=r"no report kind 'nope' in entry point group 'dacs.reports'; "
                                          r"installed: \[.*'paper'.*\]"):
        load_report("nope")


def _deployment(tmp_path, report: str):
    text = (Path(__file__).resolve().parents[2] / "deploy" / "paper.toml").read_text()
    head, _, _ = text.partition("[report]")
    path = tmp_path / "dep.toml"
    path.write_text(head + report)
    return path


def test_unknown_report_kind_stops_naming_the_file_and_field(tmp_path):
    path = _deployment(tmp_path, '[report]\nkind = "nope"\n')
    with pytest.raises(DeploymentError) as e:
        load_deployment(path)
    msg = str(e.value)
    assert str(path) in msg and "field 'report.kind'" in msg and "'nope'" in msg and "'paper'" in msg


def test_report_fields_are_the_kinds_own(tmp_path):
    with pytest.raises(DeploymentError, match=r"field 'report.colour': unknown field"):
        load_deployment(_deployment(tmp_path, '[report]\nkind = "paper"\ncolour = "red"\n'))
    assert load_deployment(_deployment(tmp_path, '[report]\nkind = "paper"\n')).report == {"kind": "paper"}
    dep = load_deployment(_deployment(tmp_path, ""))
    assert dep.report == {} and build_report(dep, tmp_path) is None
    assert dep.robots[0].judge.name == "gait" and dep.robots[0].judge is dep.robots[0].levels[1]
