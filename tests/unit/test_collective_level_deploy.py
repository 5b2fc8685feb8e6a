"""A deployment's [[collective]] table: loaded into the robots' chain (the drive's level
above is the collective), and a bad table stops with the file, the field and what was
expected."""
from __future__ import annotations

from pathlib import Path

import pytest

from deploy.run.deployment import DeploymentError, load_deployment

FILE = Path(__file__).resolve().parents[2] / "deploy" / "collective_forage.toml"
TABLE = '''[[collective]]
name = "forage"
plugin = "collective_forage"
robots = ["r0", "r1"]
below = "hunger"
params = { patches = [[0, 1], [2, 3]] }   # the world's items: west f0 f1, east f2 f3
'''


def test_the_shipped_deployment_puts_the_collective_above_each_drive():
    dep = load_deployment(FILE)
    (c,) = dep.collectives
    assert (c.name, c.robots, c.below) == ("forage", ["r0", "r1"], "hunger")
    assert dep.above_top("r0") == dep.above_top("r1") == "forage"
    assert [lv.plugin for lv in dep.robots[1].levels] == ["locomotion", "navigation_steer_items", "hunger_items"]


@pytest.mark.parametrize("change, field, expected", [
    ('robots = ["r0", "r1"]', 'robots = ["r0", "r7"]', "robots of this deployment"),
    ('robots = ["r0", "r1"]', 'robots = []', "non-empty array"),
    ('below = "hunger"', 'below = "navigation"', "the top level of robot 'r0'"),
    ('plugin = "collective_forage"', 'plugin = "nope"', "an installed level plugin"),
    ('plugin = "collective_forage"', 'plugin = "hunger"', "parameters accepted by plugin 'hunger'"),
    ('params = { patches = [[0, 1], [2, 3]] }', 'params = { patches = [[0, 1], [1]] }', "distinct item"),
    ('name = "forage"\n', 'name = "forage"\nevery = 3\n', "unknown field"),
])
def test_a_bad_collective_table_names_the_file_and_field(tmp_path, change, field, expected):
    text = FILE.read_text()
    assert text.count(TABLE) == 1
    f = tmp_path / "bad.toml"
    f.write_text(text.replace(TABLE, TABLE.replace(change, field)))
    with pytest.raises(DeploymentError, match="collective") as e:
        load_deployment(f)
    assert str(f) in str(e.value) and expected in str(e.value), str(e.value)
