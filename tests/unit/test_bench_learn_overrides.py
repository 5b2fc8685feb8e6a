"""``--set`` (dacs up, run, bench learn): parsing and applying level-parameter overrides."""
import pytest

from deploy.bench.learn import PAPER
from deploy.run.deployment import DeploymentError, load_deployment, parse_set


def test_parse_set_reads_toml_values():
    assert parse_set("gait.period_ticks=400") == ("gait", ["period_ticks"], 400)
    assert parse_set("locomotion.learner.gamma = 0.95") == ("locomotion", ["learner", "gamma"], 0.95)
    assert parse_set("locomotion.symmetry=all") == ("locomotion", ["symmetry"], "all")
    assert parse_set('locomotion.symmetry=["lr"]') == ("locomotion", ["symmetry"], ["lr"])
    for bad in ("gait", "gait=3", ".x=1", "gait.=1"):
        with pytest.raises(DeploymentError, match="LEVEL.KEY=VALUE"):
            parse_set(bad)


def test_sets_copy_and_name_bad_levels():
    dep = load_deployment(PAPER)
    new = dep.with_overrides(sets=["locomotion.learner.gamma=0.5", "gait.period_ticks=50"])
    loco = {lv.name: lv for lv in new.robots[0].levels}
    assert loco["locomotion"].params["learner"]["gamma"] == 0.5
    assert loco["gait"].params["period_ticks"] == 50
    assert "learner" not in dep.robots[0].levels[0].params   # the original is untouched
    with pytest.raises(DeploymentError, match="no level 'nav'"):
        dep.with_overrides(sets=["nav.x=1"])
    # a value the level does not accept stops before any run, naming the override
    with pytest.raises(DeploymentError, match="locomotion.learner.gamma=2.*not accepted by plugin 'locomotion'"):
        dep.with_overrides(sets=["locomotion.learner.gamma=2"])
    with pytest.raises(DeploymentError, match="not accepted by plugin .gait.*unknown parameter"):
        dep.with_overrides(sets=["gait.speed=1"])


def test_median_ranks_a_seed_that_did_not_converge_last():
    from deploy.bench.learn import median_ticks

    assert median_ticks([4673, None, 6096, 6872, None]) == 6872
    assert median_ticks([None, 7515, None, None, None]) is None
    assert median_ticks([3000, None]) is None  # the middle pair holds a non-converged seed
    assert median_ticks([3000, 5000]) == 4000
    assert median_ticks([]) is None


def test_bench_learn_reports_the_issue_keys_per_seed_and_phase():
    from deploy.bench.learn import bench_learn

    out = bench_learn(seeds=1, ticks=60, workers=1, overrides=["gait.period_ticks=15"], all_phases=True)
    assert out["ticks_to_converge"] == [None] and out["converged_all"] is False and out["median"] is None
    assert set(out["phases"]) == {"intact", "crippled"}
    steps = out["runs"][0]["phases"]["intact"]["steps"]
    assert set(steps) == {"forward", "backward", "left", "right"}


def test_bench_learn_frozen_replays_each_phase():
    from deploy.bench.learn import bench_learn

    out = bench_learn(seeds=1, ticks=120, workers=1, overrides=["gait.period_ticks=15"], all_phases=True,
                      frozen=True)
    for name in ("intact", "crippled"):
        fr = out["phases"][name]["frozen"]
        assert set(fr["gaits"]) == {"forward", "backward", "left", "right"} and fr["ticks_to_converge"] == [None]
        assert set(out["runs"][0]["phases"][name]["frozen"]["late_progress"]) == set(fr["gaits"])


def test_cost_curve_windows_and_plot(tmp_path):
    from deploy.bench.learn import cost_curve, plot_curves

    steps = [{"tick": t, "phase": ph, "command": g, "cost": c} for t, ph, g, c in
             [(105, 0, "forward", 9.0), (390, 0, "forward", 3.0), (420, 0, "forward", 5.0),
              (150, 0, "left", 4.0), (1050, 1, "forward", 7.0), (999, 0, "right", 2.0)]]
    c = cost_curve(steps, phase=0, start=100, ticks=900, window=300)     # windows 100-399, 400-699, 700-999
    assert c["forward"] == [6.0, 5.0, None] and c["left"] == [4.0, None, None]
    assert c["right"] == [None, None, 2.0] and c["backward"] == [None] * 3   # the last tick in the last window
    assert cost_curve(steps, phase=1, start=1000, ticks=300, window=300)["forward"] == [7.0]
    runs = [{"phases": {"intact": {"curve": {"forward": [6.0, 5.0], "backward": [None, None],
                                             "left": [4.0, 3.5], "right": [None, 2.0]}}}}] * 3
    plot_curves({"phases": {"intact": {}}, "runs": runs, "seeds": [1, 2, 3], "overrides": [], "window": 300},
                tmp_path / "c.png")
    from deploy.bench.learn import schedule_window
    dep = load_deployment(PAPER)
    assert schedule_window(dep) == 800
    assert schedule_window(dep.with_overrides(sets=["gait.period_ticks=50"])) == 200
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from deploy.bench.learn import bench_learn
    with pytest.raises(DeploymentError, match="--plot .*existing folder"):
        bench_learn(seeds=1, plot=tmp_path / "no" / "c.png")   # before any run
