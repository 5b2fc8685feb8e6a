import pytest

from dacs_bus import keys


def test_build_and_parse_round_trip():
    for k, want in [
        (keys.cmd("r0", "locomotion"), ("r0", "locomotion", "cmd")),
        (keys.report("r1", "gait"), ("r1", "gait", "report")),
        (keys.telemetry("r0", "gait"), ("r0", "gait", "telemetry")),
        (keys.policy("r0", "locomotion"), ("r0", "locomotion", "policy")),
        (keys.alive("r0", "locomotion"), ("r0", "locomotion", "alive")),
        (keys.act("r0"), ("r0", "world", "act")),
        (keys.sense("r-2"), ("r-2", "world", "sense")),
        (keys.fault("r0"), ("r0", "world", "fault")),
        (keys.reset("r0"), ("r0", "world", "reset")),
        (keys.world_alive("world"), ("_world", "world", "alive")),
        (keys.world_done("w1"), ("_world", "w1", "done")),
        (keys.health("r0.locomotion"), ("_svc", "r0.locomotion", "health")),
        (keys.service_alive("recorder"), ("_svc", "recorder", "alive")),
    ]:
        p = keys.parse(k)
        assert (p.robot, p.level, p.topic) == want


def test_scheme_strings():
    assert keys.act("r0") == "dacs/r0/world/act"
    assert keys.cmd("r0", "locomotion") == "dacs/r0/locomotion/cmd"


@pytest.mark.parametrize("bad", ["", "a/b", "*", "_x", "a b", "é", "a.b"])
def test_bad_names_rejected(bad):
    with pytest.raises(keys.KeyError_):
        keys.cmd(bad, "locomotion")


@pytest.mark.parametrize("bad", ["dacs/r0/world/cmd", "dacs/r0/gait/act", "x/r0/gait/cmd", "dacs/r0/gait",
                                 "dacs/_svc/x/done", "dacs/r0/gait/cmd/extra"])
def test_parse_rejects(bad):
    with pytest.raises(keys.KeyError_):
        keys.parse(bad)


def test_unknown_topic():
    with pytest.raises(keys.KeyError_):
        keys.level_key("r0", "gait", "nope")
