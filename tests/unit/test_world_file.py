"""World files (TOML): the shipped worlds load; invalid content names file, field, expectation."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from world import Simulation, WorldFileError, WorldSpec, bundled_world, load_world_file, parse_world
from world.worldfile import CLIFF_MIN_HEIGHT


def write(tmp_path, text, name="w.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_flat_file_is_the_default_world():
    spec = load_world_file(bundled_world("flat"))
    assert spec == WorldSpec()
    assert spec.source.endswith("flat.toml")


def test_landscape_has_every_element_and_runs():
    spec = load_world_file(bundled_world("landscape"))
    assert spec.ramps and spec.plateaus and spec.cliffs and spec.walls
    names = {s.name for s in spec.substances}
    assert {"ice", "mud", "food"} <= names
    ice = next(s for s in spec.substances if s.name == "ice")
    mud = next(s for s in spec.substances if s.name == "mud")
    assert ice.friction < 0.2 and mud.drag > 0 and mud.friction > 1.0
    with Simulation(spec, robots=tuple(r.name for r in spec.robots)) as s:
        mesa = s.readings("r_mesa")
        assert mesa["pose"][2] > 0.5                             # it starts on the mesa
        out = s.step({"r0": [0, 0, 0, 0]})
        assert set(out) == {r.name for r in spec.robots}


def test_defaults_and_conversions(tmp_path):
    spec = load_world_file(write(tmp_path, """
        [[ramps]]
        center = [1, 2]
        length = 1
        width = 2
        slope_deg = 10
        [[substances]]
        name = "mud"
        center = [0, 0]
        size = [1, 1]
        [[robots]]
        name = "a"
        position = [3, 4]
    """))
    assert spec.ramps[0].center == (1.0, 2.0) and spec.ramps[0].yaw_deg == 0.0
    assert spec.substances[0].drag > 0                            # mud's defaults
    assert spec.start_for("a", 0).position == (3.0, 4.0)
    assert spec.start_for("b", 2).position == (0.0, 2 * spec.robot_spacing)


BAD = [
    ("[[ramps]]\ncenter=[0,0]\nlength=1\nwidth=1\nslope_deg=10\n"
     "[[ramps]]\ncenter=[0,0]\nlength=1\nwidth=1\nslope_deg=80\n",
     "ramps[1].slope_deg", "<= 45"),
    ("[[ramps]]\ncenter=[0,0]\nlength=1\nwidth=1\nslop_deg=10\n", "ramps[0].slop_deg",
     "unknown key, expected one of: base_z, center"),
    ("[[ramps]]\ncenter=[0,0]\nlength=1\nwidth=1\n", "ramps[0].slope_deg", "required"),
    ("colour = 3\n", "colour", "unknown key"),
    ("[[plateaus]]\ncenter=[0,0]\nsize=[1,-1]\nheight=0.1\n", "plateaus[0].size[1]", "> 0"),
    ("[[plateaus]]\ncenter=[0]\nsize=[1,1]\nheight=0.1\n", "plateaus[0].center", "2 numbers"),
    ("[[cliffs]]\ncenter=[0,0]\nsize=[1,1]\nheight=0.1\n", "cliffs[0].height", f">= {CLIFF_MIN_HEIGHT}"),
    ("[[walls]]\ncenter=[0,0]\nlength='long'\n", "walls[0].length", "number"),
    ("[[substances]]\nname='ice'\ncenter=[0,0]\nsize=[1,1]\nfriction=-1\n",
     "substances[0].friction", ">= 0"),
    ("[[substances]]\nname='9lives'\ncenter=[0,0]\nsize=[1,1]\n", "substances[0].name", "name"),
    ("[[robots]]\nname='a'\nposition=[0,0]\n[[robots]]\nname='a'\nposition=[1,0]\n",
     "robots[1].name", "not used before"),
    ("[ground]\nenabled='yes'\n", "ground.enabled", "true or false"),
    ("[physics]\nsubsteps=0\n", "physics.substeps", "integer from 1"),
    ("[physics]\ntimestep=true\n", "physics.timestep", "number"),
    ("ramps = 3\n", "ramps", "array of tables"),
    ("[ramps]\ncenter=[0,0]\n", "ramps", "array of tables"),
]


@pytest.mark.parametrize("text, field, expected", BAD)
def test_invalid_content_names_file_field_and_expectation(tmp_path, text, field, expected):
    path = write(tmp_path, text)
    with pytest.raises(WorldFileError) as info:
        load_world_file(path)
    msg = str(info.value)
    assert str(path) in msg
    assert f"{field}:" in msg
    assert "expected" in msg and expected in msg


def test_invalid_toml_and_missing_file(tmp_path):
    path = write(tmp_path, "name = \n")
    with pytest.raises(WorldFileError, match="w.toml: expected valid TOML"):
        load_world_file(path)
    with pytest.raises(WorldFileError, match="cannot read"):
        load_world_file(tmp_path / "missing.toml")


def test_world_file_error_is_a_value_error():
    assert issubclass(WorldFileError, ValueError)


@settings(max_examples=30, deadline=None)
@given(st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12))
def test_unknown_keys_are_always_rejected(key):
    known = {"name", "description", "floor_z", "robot_spacing", "ground", "physics", "ramps",
             "plateaus", "cliffs", "walls", "substances", "robots", "food", "falls", "rooms", "doorways",
             "center", "length", "thickness", "height", "yaw_deg", "friction"}
    if key in known:
        return
    with pytest.raises(WorldFileError, match=f"gen.toml: {key}: unknown key, expected one of"):
        parse_world({key: 1}, source="gen.toml")
    with pytest.raises(WorldFileError, match=rf"walls\[0\]\.{key}: unknown key"):
        parse_world({"walls": [{"center": [0, 0], "length": 1, key: 1}]}, source="gen.toml")


def test_cone_friction_switch_reaches_the_engine(tmp_path):
    spec = load_world_file(write(tmp_path, "[physics]\ncone_friction = true\n"))
    assert spec.physics.cone_friction is True and WorldSpec().physics.cone_friction is False
    from world.scripted_gaits import GAITS
    turned = []
    for s in (WorldSpec(), spec):  # the scripted left turn turns by different amounts
        with Simulation(s) as sim:
            turned.append(sum(sim.step({"r0": GAITS["left"][t % 4]})["r0"]["motion"][2] for t in range(12)))
    assert abs(turned[0] - turned[1]) > 1e-3, turned
    with pytest.raises(WorldFileError, match=r"physics\.cone_friction"):
        load_world_file(write(tmp_path, "[physics]\ncone_friction = 1\n", "bad.toml"))


def test_h_fault_is_parsed_and_checked(tmp_path):
    spec = load_world_file(write(tmp_path, '[physics]\nh_fault = "no_traction"\n'))
    assert spec.physics.h_fault == "no_traction" and WorldSpec().physics.h_fault == "free"
    with pytest.raises(WorldFileError, match=r'bad.toml: physics\.h_fault: expected "free" or "no_traction"'):
        load_world_file(write(tmp_path, '[physics]\nh_fault = "limp"\n', "bad.toml"))


def test_every_shipped_world_file_loads():
    from pathlib import Path

    files = sorted((Path(__file__).resolve().parents[2] / "world").glob("*.toml"))
    assert len(files) >= 5
    for f in files:
        assert load_world_file(f).name == f.stem, f
