"""The locomotion ABM of ``deploy/paper.toml`` learns all four gaits in real physics
(in-process, seed 1, the intact phase of 8,000 ticks): each gait's cost per
performed step falls from the phase's first 2,000 ticks to its last 2,000, to a
gait that really moves the body the commanded way.

Measured on the development machine (seed 1): late means 3.9-6.4 per step with
160-450 steps per gait in the phase, late net progress 82-99 cm and 246-287
degrees per 100 ticks; the bounds leave room for another machine's floating
point to take the trace elsewhere.
"""
import csv
import json
from pathlib import Path

from deploy.analysis import analyse
from deploy.deployment import load_deployment
from deploy.inproc import run_inproc

PAPER = Path(__file__).resolve().parents[2] / "deploy" / "paper.toml"


def test_paper_locomotion_learns_four_gaits_in_the_intact_phase(tmp_path):
    dep = load_deployment(PAPER)
    dep.phases = dep.phases[:1]
    dep = dep.with_overrides(seed=1)
    run_inproc(dep, tmp_path)
    analyse(dep, tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "steps.csv")))
    gaits = json.loads((tmp_path / "summary.json").read_text())["phases"]["intact"]["gaits"]
    for gait in ("forward", "backward", "left", "right"):
        early = [float(r["cost"]) for r in rows if r["command"] == gait and int(r["tick"]) < 2000]
        late = [float(r["cost"]) for r in rows if r["command"] == gait and int(r["tick"]) >= 6000]
        assert len(late) >= 20, f"{gait}: only {len(late)} performed steps in ticks 6000-8000"
        late_mean = sum(late) / len(late)
        assert late_mean < 25.0, f"{gait}: {late_mean:.1f} per step late"
        if early:
            assert late_mean < sum(early) / len(early), f"{gait}: the cost per step did not fall"
        # cm (forward, backward) or degrees (turns) along the gait per 100 ticks in force
        assert gaits[gait]["late_progress_per_100_ticks"] > 20.0, (gait, gaits[gait])
