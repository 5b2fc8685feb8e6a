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


def test_bench_learn_reports_the_issue_keys_per_seed_and_phase(tmp_path):
    from deploy.bench.learn import bench_learn

    out = bench_learn(seeds=1, ticks=60, workers=1, overrides=["gait.period_ticks=15"], all_phases=True,
                      cache=tmp_path)
    strict = out["strict"]
    assert strict["ticks_to_converge"] == [None] and strict["converged_all"] is False and strict["median"] is None
    assert set(out["phases"]) == {"intact", "crippled"}
    run = out["runs"][0]["phases"]["intact"]
    assert set(run["steps"]) == {"forward", "backward", "left", "right"}
    assert set(run["ticks_to_level"]) == set(run["cost_vs_scripted"]) == set(run["steps"])
    assert set(out["scripted"]) == {"intact", "crippled"} and out["seeds_all_at_level"] in (0, 1)
    assert set(out["ticks_to_level"]) == {"intact", "crippled", "all"}
    assert len(list(tmp_path.glob("scripted-trots-*.json"))) == 1   # the trots' run, cached


def test_the_level_criterion_against_the_trots():
    """ticks_to_level: from the first step whose 20-step rolling mean stays within 1.5x of
    the trot's cost; the ratios are the late figures over the trot's."""
    from deploy.bench.learn import against_scripted

    costs = [30.0] * 20 + [5.0] * 40          # the rolling mean is 30 - 1.25 k with k cheap steps in it: <= 6 at k = 20
    steps = [{"phase": 1, "command": "forward", "tick": 1000 + 10 * i, "cost": c} for i, c in enumerate(costs)]
    ref = {"forward": {"cost": 4.0, "progress": 200.0}, "left": {"cost": 3.0, "progress": 500.0}}
    out = against_scripted(steps, 1, 1000, ref, {"forward": 5.0, "left": None}, {"forward": 100.0, "left": 250.0})
    assert out["ticks_to_level"] == {"forward": 390, "left": None}   # step 39, tick 1390
    assert out["cost_vs_scripted"] == {"forward": 1.25, "left": None}
    assert out["progress_vs_scripted"] == {"forward": 0.5, "left": 0.5}


def test_the_trots_reference_is_run_once_per_world(tmp_path, monkeypatch):
    import deploy.run.inproc as inproc
    from deploy.bench.learn import scripted_reference
    from deploy.run.deployment import load_deployment

    dep = load_deployment(PAPER).with_overrides(ticks=40, sets=["gait.period_ticks=10"])
    first = scripted_reference(dep, tmp_path)
    assert set(first) == {"intact", "crippled"} and set(first["intact"]) == {"forward", "backward", "left", "right"}
    monkeypatch.setattr(inproc, "run_inproc", lambda *a, **k: (_ for _ in ()).throw(AssertionError("ran again")))
    assert scripted_reference(dep, tmp_path) == first
    other = dep.with_overrides(world_file=str(PAPER.parents[1] / "world" / "flat.toml"))
    with pytest.raises(AssertionError, match="ran again"):
        scripted_reference(other, tmp_path)   # another world: its own reference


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
    plot_curves({"phases": {"intact": {}}, "runs": runs, "seeds": [1, 2, 3], "overrides": [], "window": 300,
                 "scripted": {"intact": {"forward": {"cost": 4.0}, "left": {"cost": None}}}, "level": 1.5},
                tmp_path / "c.png")
    from deploy.bench.learn import schedule_window
    dep = load_deployment(PAPER)
    assert schedule_window(dep) == 800
    assert schedule_window(dep.with_overrides(sets=["gait.period_ticks=50"])) == 200
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from deploy.bench.learn import bench_learn
    with pytest.raises(DeploymentError, match="--plot .*existing folder"):
        bench_learn(seeds=1, plot=tmp_path / "no" / "c.png")   # before any run


def test_the_trot_probe_reads_a_learned_level(tmp_path):
    """A short paper run's end-of-intact policy: the trot's states and its untried actions."""
    from deploy.bench.trot_probe import probe
    from deploy.run.inproc import run_inproc

    run_inproc(load_deployment(PAPER).with_overrides(ticks=400), tmp_path / "run")
    out = probe(tmp_path / "run" / "checkpoints" / "r0.locomotion.phase0.ckpt", ticks=12)
    assert set(out["gaits"]) == {"forward", "backward", "left", "right"}
    for g in out["gaits"].values():
        assert 0 <= g["trot_action_tried"] <= g["states_known"] <= 12
    with pytest.raises(ValueError, match="faults"):
        probe(tmp_path / "run" / "checkpoints" / "r0.locomotion.ckpt", ticks=4)   # learned crippled
