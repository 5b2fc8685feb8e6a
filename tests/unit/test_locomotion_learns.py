"""The locomotion ABM of ``deploy/paper.toml`` learns all four gaits in real physics
(in-process, seed 1, the first 3,600 ticks of the intact phase): each gait's cost
per performed step falls from its first 800 ticks to its last 800, to a gait.

Measured on the development machine (seeds 1-4), late means 4.5-15.9 per step with
25-80 steps per gait, early means 15-240; the bounds leave room for another
machine's floating point to take the trace elsewhere.
"""
import csv
from pathlib import Path

from deploy.analysis import analyse
from deploy.deployment import load_deployment
from deploy.inproc import run_inproc

PAPER = Path(__file__).resolve().parents[2] / "deploy" / "paper.toml"


def test_paper_locomotion_learns_four_gaits_in_3600_ticks(tmp_path):
    dep = load_deployment(PAPER)
    dep.phases = dep.phases[:1]
    dep = dep.with_overrides(seed=1, ticks=3600)
    run_inproc(dep, tmp_path)
    analyse(dep, tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "steps.csv")))
    for gait in ("forward", "backward", "left", "right"):
        early = [float(r["cost"]) for r in rows if r["command"] == gait and int(r["tick"]) < 800]
        late = [float(r["cost"]) for r in rows if r["command"] == gait and int(r["tick"]) >= 2800]
        assert len(late) >= 20, f"{gait}: only {len(late)} performed steps in ticks 2800-3600"
        late_mean = sum(late) / len(late)
        assert late_mean < 25.0, f"{gait}: {late_mean:.1f} per step late"
        if early:
            assert late_mean < sum(early) / len(early), f"{gait}: the cost per step did not fall"
