"""The shipped deployments run on the code's defaults (the measured settings); the
paper's literal rule is one preset, deploy/paper_rule.toml."""
import csv
from pathlib import Path

from dacs_bus.checkpoint import load_checkpoint
from dacs_bus.params import parse
from deploy.run.deployment import load_deployment
from deploy.run.inproc import run_inproc
from services.levels.locomotion import LocomotionParams

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"


def _levels(dep):
    return [lv for r in dep.robots for lv in r.levels]


def test_no_shipped_deployment_repeats_the_defaults():
    for f in sorted(DEPLOY.glob("*.toml")):
        dep = load_deployment(f)
        for lv in _levels(dep):
            if lv.plugin == "locomotion" and f.name != "paper_rule.toml":
                assert lv.params == {}, f"{f.name}: {lv.name} repeats settings: {lv.params}"
        assert len(f.read_text().splitlines()) <= 60, f"{f.name} is long"


def test_the_paper_rule_preset_runs_the_papers_td_rule(tmp_path):
    dep = load_deployment(DEPLOY / "paper_rule.toml")
    loco = next(lv for lv in _levels(dep) if lv.name == "locomotion")
    cfg, default = parse(LocomotionParams, loco.params), parse(LocomotionParams, {})
    assert (cfg.learner_kind, cfg.state_features, cfg.symmetry, cfg.shaping) == ("td", "paper", "none", 0.0)
    assert (default.learner_kind, default.state_features, default.symmetry) == ("hybrid", "posture", "all")
    out = tmp_path / "run"
    run_inproc(dep.with_overrides(ticks=240), out)
    learner = load_checkpoint(out / "checkpoints" / "r0.locomotion.ckpt")[0]["plugin"]["abm"]["learner"]
    assert learner["format"] == "dacs.abm.TDLearner" and learner["config"]["gamma"] == 0.9
    rows = list(csv.DictReader(open(out / "trace" / "r0.locomotion.csv")))
    assert len(rows) == 240 and all(len(r["state"].split()) == 16 for r in rows)  # Eq. 18: 4 readings a leg
    actions = {r["action"] for r in rows}
    assert len(actions) > 20   # unpruned: every joint action may be tried


def test_every_plugin_describes_its_parameters_with_the_defaults_it_runs_with():
    """``dacs params PLUGIN`` for every installed plugin, a learner's fields by the level's own
    defaults; a setting with no usable default (a collective's robots) shows its declaration."""
    from dacs_bus.params import describe
    from dacs_bus.plugin import available_plugins, load_plugin_class

    for name in available_plugins():
        cls = load_plugin_class(name)
        rows = describe(cls.Params) if cls.Params is not None else []
        assert len({r["name"] for r in rows}) == len(rows), name
    loco = {r["name"]: r["default"] for r in describe(load_plugin_class("locomotion").Params)}
    assert loco["learner.gamma"] == 0.95 and loco["learner.exploration.z0"] == 5.0 and loco["symmetry"] == "all"
    assert loco["learner.exploration.n0"] == 100.0
    nav = {r["name"]: r["default"] for r in describe(load_plugin_class("navigation").Params)}
    assert nav["learner.trace_decay"] == 0.8 and nav["faulty.yaw_tol_rad"] == 0.2


def test_a_learner_table_changes_only_the_keys_it_names_in_nested_tables_too():
    from dacs_bus.params import parse
    from services.levels.locomotion import LocomotionParams

    p = parse(LocomotionParams, {"learner": {"exploration": {"z0": 3.0}, "eta": 0.3}})
    assert (p.learner.exploration.z0, p.learner.exploration.n0) == (3.0, 100.0)  # n0: the level's default
    assert (p.learner.eta, p.learner.gamma) == (0.3, 0.95)
