from pathlib import Path

import pytest

from deploy.run.deployment import DeploymentError, load_deployment

GOOD = """
[run]
name = "t"
seed = 3
[bus]
port = 7500
[restart]
policy = "always"
max_restarts = 2
[[phases]]
name = "a"
ticks = 100
[[phases]]
name = "b"
ticks = 300
faults = [{ robot = "r0", leg = 0, direction = "h" }]
[[robots]]
name = "r0"
[[robots.levels]]
name = "ctl"
plugin = "scripted"
[[robots.levels]]
name = "top"
plugin = "commander"
params = { command = 1 }
restart = { policy = "never" }
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "d.toml"
    p.write_text(text)
    return p


def test_good_file(tmp_path):
    d = load_deployment(write(tmp_path, GOOD))
    assert d.ticks == 400 and d.port == 7500 and d.restart.policy == "always"
    assert [lv.name for lv in d.robots[0].levels] == ["ctl", "top"]
    assert d.robots[0].levels[1].restart.policy == "never"
    assert d.phases[1].faults == [{"robot": "r0", "leg": 0, "direction": "h", "disabled": True}]
    s = d.with_overrides(seed=9, ticks=40)
    assert s.seed == 9 and [p.ticks for p in s.phases] == [10, 30]
    assert d.level_seed("r0", d.robots[0].levels[0]) != d.level_seed("r0", d.robots[0].levels[1])


def test_world_override(tmp_path):
    d = load_deployment(write(tmp_path, GOOD))
    w = d.with_overrides(world_file="world/flat_cone.toml")  # relative to the repository
    assert w.world_file.endswith("flat_cone.toml") and d.world_file != w.world_file
    with pytest.raises(DeploymentError, match="--world 'nope.toml': expected an existing world file"):
        d.with_overrides(world_file="nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[physics]\ncone_friction = 1\n")
    with pytest.raises(DeploymentError, match=r"--world: .*bad.toml: physics\.cone_friction"):
        d.with_overrides(world_file=str(bad))


@pytest.mark.parametrize("old,new,field,expected", [
    ('port = 7500', 'port = "x"', "bus.port", "an integer"),
    ('port = 7500', 'port = 70000', "bus.port", "TCP port"),
    ('policy = "always"', 'policy = "sometimes"', "restart.policy", "one of"),
    ('ticks = 100', 'ticks = 0', "phases[0].ticks", ">= 1"),
    ('leg = 0', 'leg = 5', "phases[1].faults[0].leg", "0..3"),
    ('direction = "h"', 'direction = "x"', "phases[1].faults[0].direction", "'v'"),
    ('robot = "r0", leg', 'robot = "r9", leg', "phases[1].faults[0].robot", "one of the robots"),
    ('plugin = "scripted"', 'plugin = "nosuch"', "robots[0].levels[0].plugin", "installed level plugin"),
    ('plugin = "scripted"', 'plugin = "commander"', "robots[0].levels[0].plugin", "bottom"),
    ('params = { command = 1 }', 'params = { command = "x" }', "robots[0].levels[1].params", "command"),
    ('name = "r0"', 'name = "r 0"', "robots[0].name", "letters"),
    ('seed = 3', 'seed = 3\nbogus = 1', "run.bogus", "unknown field"),
    ('[run]\nname = "t"', '[run]\nnamex = "t"', "run.name", "required"),
])
def test_bad_fields_name_file_field_expected(tmp_path, old, new, field, expected):
    assert old in GOOD
    p = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(DeploymentError) as e:
        load_deployment(p)
    msg = str(e.value)
    assert str(p) in msg and f"'{field}'" in msg and expected in msg, msg


def test_not_toml_and_missing(tmp_path):
    with pytest.raises(DeploymentError, match="not valid TOML"):
        load_deployment(write(tmp_path, "[run\n"))
    with pytest.raises(DeploymentError, match="no such deployment file"):
        load_deployment(tmp_path / "nope.toml")


def test_shipped_deployments_load():
    root = Path(__file__).resolve().parents[2]
    for f in list((root / "deploy").glob("*.toml")) + list((root / "tests").rglob("deployments/*.toml")):
        load_deployment(f)


def test_levels_from_copies_an_earlier_robots_levels(tmp_path):
    text = GOOD + '[[robots]]\nname = "r1"\nlevels_from = "r0"\n'
    d = load_deployment(write(tmp_path, text))
    r0, r1 = d.robots
    assert [(lv.name, lv.plugin, lv.params) for lv in r1.levels] == [(lv.name, lv.plugin, lv.params) for lv in r0.levels]
    assert r1.levels[1].params is not r0.levels[1].params  # a copy: --set on one table leaves the other
    assert d.level_seed("r0", r0.levels[0]) != d.level_seed("r1", r1.levels[0])  # each robot its own seed
    for extra, expected in (('levels_from = "r9"', "an earlier robot with levels (r0)"),
                            ('levels_from = "r0"\nexternal_controller = "ctl"', "no levels or external_controller")):
        p = write(tmp_path, GOOD + f'[[robots]]\nname = "r1"\n{extra}\n')
        with pytest.raises(DeploymentError) as e:
            load_deployment(p)
        assert str(p) in str(e.value) and "'robots[1].levels_from'" in str(e.value) and expected in str(e.value)


def test_a_levels_actions_must_be_the_commands_of_the_level_below(tmp_path, monkeypatch):
    p = write(tmp_path, GOOD + '[[robots.levels]]\nname = "drive"\nplugin = "gait"\n')
    with pytest.raises(DeploymentError) as e:  # the commander takes no commands
        load_deployment(p)
    assert str(e.value).startswith(
        f"{p}: field 'robots[0].levels[2].plugin': plugin 'gait' sends commands "
        f"['forward', 'backward', 'left', 'right'] but the level below ('top', plugin 'commander') accepts []")
    from services.levels.scripted import ScriptedController

    monkeypatch.setattr(ScriptedController, "commands", ("forward", "left", "backward", "right"))
    with pytest.raises(DeploymentError, match=r"field 'robots\[0\].levels\[1\].plugin': plugin 'commander' sends "
                                              r"commands \['forward', 'backward', 'left', 'right'\] but the level "
                                              r"below \('ctl', plugin 'scripted'\) accepts \['forward', 'left'"):
        load_deployment(write(tmp_path, GOOD))  # the same names in another order: another command per index
    monkeypatch.undo()
    load_deployment(write(tmp_path, GOOD))
