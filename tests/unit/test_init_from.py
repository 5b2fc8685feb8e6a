"""``--init DIR``: a run whose levels start from another run's learned state."""
import csv

import pytest

from dacs_bus.checkpoint import load_checkpoint
from deploy.bench.learn import PAPER
from deploy.run.deployment import DeploymentError, load_deployment
from deploy.run.inproc import run_inproc
from services.abm.actions import decode_action
from services.levels.locomotion import LocomotionLevel


def _learner(out, name="r0.locomotion.ckpt"):
    return load_checkpoint(out / "checkpoints" / name)[0]["plugin"]["abm"]["learner"]


def test_init_from_a_run_and_frozen_replays_its_policy_unchanged(tmp_path):
    first = tmp_path / "first"
    run_inproc(load_deployment(PAPER).with_overrides(ticks=240), first)
    learned = _learner(first, "r0.locomotion.phase0.ckpt")

    dep = load_deployment(PAPER).with_overrides(ticks=120, init_from=str(first), init_phase=0,
                                                sets=["locomotion.frozen=true"])
    again = tmp_path / "again"
    run_inproc(dep, again)
    assert _learner(again) == learned            # started from it, and learned nothing
    # every action is the greedy one of the learned evaluations
    lv = next(lv for lv in dep.robots[0].levels if lv.name == "locomotion")
    policy = LocomotionLevel(lv.params, dep.level_seed("r0", lv))
    policy.load_state_dict(load_checkpoint(first / "checkpoints" / "r0.locomotion.phase0.ckpt")[0]["plugin"])
    rows = list(csv.DictReader(open(again / "trace" / "r0.locomotion.csv")))
    assert len(rows) == 120
    for r in rows:
        s = tuple(int(x) for x in r["state"].split())
        assert [int(x) for x in r["action"].split()] == list(decode_action(policy.abm.learner.greedy(int(r["command"]), s)))

    # without frozen the same start learns on
    run_inproc(load_deployment(PAPER).with_overrides(ticks=120, init_from=str(first), init_phase=0),
               tmp_path / "learns")
    assert _learner(tmp_path / "learns") != learned


def test_init_errors_name_what_is_missing(tmp_path):
    dep = load_deployment(PAPER)
    with pytest.raises(DeploymentError, match=r"--init .*no checkpoint for any of the levels .*r0\.locomotion"):
        dep.with_overrides(init_from=str(tmp_path))
    with pytest.raises(DeploymentError, match="--init-phase 0: needs --init DIR"):
        dep.with_overrides(init_phase=0)
    assert dep.init_checkpoint("r0", "locomotion") is None


def test_a_run_into_an_earlier_runs_folder_is_refused(tmp_path, capsys):
    from deploy.cli import main

    out = tmp_path / "out"
    assert main(["run", str(PAPER), "--ticks", "20", "--out", str(out), "--quiet"]) == 0
    before = sorted(p.name for p in (out / "checkpoints").iterdir())
    assert main(["run", str(PAPER), "--ticks", "20", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "holds an earlier run's checkpoints/ and trace/" in err and f"--init {out}" in err
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == before   # nothing touched
