"""The locomotion ABM of ``deploy/paper.toml`` learns all four gaits in real physics
(in-process, seed 1, the intact phase of 8,000 ticks): each gait's cost per
performed step falls from its first 20 steps to the phase's last 2,000 ticks, to
a gait that really moves the body the commanded way. (The turns are learned within
the first 2,000 ticks, so the whole first 2,000 ticks is not "before learning".)

Measured on the development machine (seed 1, the anchor-friction world): first 20
steps 12.3-57.5 per step, late means 5.3-7.8, late net progress 106-112 cm and
253-265 degrees per 100 ticks; the bounds leave room for another machine's floating
point to take the trace elsewhere.
"""
import csv
import json
from pathlib import Path

import pytest

from deploy.reports.analysis import analyse
from deploy.run.deployment import load_deployment
from deploy.run.inproc import run_inproc

PAPER = Path(__file__).resolve().parents[2] / "deploy" / "paper.toml"
pytestmark = pytest.mark.slow  # 8,000 ticks of physics and learning (~30 s): ./dev test -m slow


def test_paper_locomotion_learns_four_gaits_in_the_intact_phase(tmp_path):
    dep = load_deployment(PAPER)
    dep.phases = dep.phases[:1]
    dep = dep.with_overrides(seed=1)
    run_inproc(dep, tmp_path)
    analyse(dep, tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "steps.csv")))
    gaits = json.loads((tmp_path / "summary.json").read_text())["phases"]["intact"]["gaits"]
    for gait in ("forward", "backward", "left", "right"):
        early = [float(r["cost"]) for r in rows if r["command"] == gait][:20]
        late = [float(r["cost"]) for r in rows if r["command"] == gait and int(r["tick"]) >= 6000]
        assert len(late) >= 20, f"{gait}: only {len(late)} performed steps in ticks 6000-8000"
        late_mean = sum(late) / len(late)
        assert late_mean < 25.0, f"{gait}: {late_mean:.1f} per step late"
        assert late_mean < sum(early) / len(early), f"{gait}: the cost per step did not fall"
        # cm (forward, backward) or degrees (turns) along the gait per 100 ticks in force
        assert gaits[gait]["late_progress_per_100_ticks"] > 20.0, (gait, gaits[gait])
