"""``dacs bench learn --set``: parsing and applying level-parameter overrides."""
import pytest

from deploy.bench.learn import PAPER, apply_overrides, parse_override
from deploy.deployment import DeploymentError, load_deployment


def test_parse_override_reads_toml_values():
    assert parse_override("gait.period_ticks=400") == ("gait", ["period_ticks"], 400)
    assert parse_override("locomotion.learner.gamma = 0.95") == ("locomotion", ["learner", "gamma"], 0.95)
    assert parse_override("locomotion.symmetry=all") == ("locomotion", ["symmetry"], "all")
    assert parse_override('locomotion.symmetry=["lr"]') == ("locomotion", ["symmetry"], ["lr"])
    for bad in ("gait", "gait=3", ".x=1", "gait.=1"):
        with pytest.raises(DeploymentError, match="LEVEL.KEY=VALUE"):
            parse_override(bad)


def test_apply_overrides_copies_and_names_bad_levels():
    dep = load_deployment(PAPER)
    new = apply_overrides(dep, ["locomotion.learner.gamma=0.5", "gait.period_ticks=50"])
    loco = {lv.name: lv for lv in new.robots[0].levels}
    assert loco["locomotion"].params["learner"]["gamma"] == 0.5
    assert loco["gait"].params["period_ticks"] == 50
    assert dep.robots[0].levels[0].params["learner"]["gamma"] == 0.95   # the original is untouched
    with pytest.raises(DeploymentError, match="no level 'nav'"):
        apply_overrides(dep, ["nav.x=1"])
    # a value the level does not accept stops before any run, naming the override
    with pytest.raises(DeploymentError, match="locomotion.learner.gamma=2.*not accepted by plugin 'locomotion'"):
        apply_overrides(dep, ["locomotion.learner.gamma=2"])
    with pytest.raises(DeploymentError, match="not accepted by plugin 'gait'.*unknown gait drive"):
        apply_overrides(dep, ["gait.speed=1"])


def test_bench_learn_reports_the_issue_keys_per_seed_and_phase():
    from deploy.bench.learn import bench_learn

    out = bench_learn(seeds=1, ticks=60, workers=1, overrides=["gait.period_ticks=15"], all_phases=True)
    assert out["ticks_to_converge"] == [None] and out["converged_all"] is False and out["median"] is None
    assert set(out["phases"]) == {"intact", "crippled"}
    steps = out["runs"][0]["phases"]["intact"]["steps"]
    assert set(steps) == {"forward", "backward", "left", "right"}
