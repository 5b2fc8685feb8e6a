import math

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dacs_bus.codec import (SCHEMA_VERSION, Act, CodecError, Cmd, Done, Fault, Report, Reset, Sense, Telemetry,
                            decode, encode)

ticks = st.integers(min_value=0, max_value=2**40)
finite = st.floats(allow_nan=False, allow_infinity=False)
names = st.text(min_size=1, max_size=12)
plain = st.recursive(st.none() | st.booleans() | st.integers(-2**40, 2**40) | finite | st.text(max_size=8),
                     lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=4),
                     max_leaves=20)
messages = st.one_of(
    st.builds(Sense, tick=ticks, robot=names, phase=st.integers(0, 9),
              readings=st.dictionaries(st.text(max_size=8), plain, max_size=6), resend=st.booleans()),
    st.builds(Act, tick=ticks, robot=names, action=st.lists(st.integers(0, 4), min_size=4, max_size=4)),
    st.builds(Cmd, tick=ticks, command=st.integers(0, 10), r_g=finite, performed=st.booleans(),
              verdicts=st.lists(st.booleans(), max_size=4), goals=st.lists(finite, max_size=4),
              potentials=st.lists(st.lists(finite, min_size=2, max_size=2), max_size=4)),
    st.builds(Report, tick=ticks, cost=finite),
    st.builds(Fault, tick=ticks, leg=st.integers(0, 3), direction=st.sampled_from(["v", "h"]),
              disabled=st.booleans()),
    st.builds(Reset, tick=ticks),
    st.builds(Telemetry, tick=ticks, data=st.dictionaries(st.text(max_size=8), plain, max_size=6)),
    st.builds(Done, tick=ticks, status=st.integers(-5, 5)),
)


@given(messages)
@settings(max_examples=300)
def test_round_trip(msg):
    assert decode(encode(msg)) == msg


@given(st.binary(max_size=300))
@settings(max_examples=500)
def test_random_bytes_only_raise_codec_error(data):
    try:
        decode(data)
    except CodecError:
        pass


@given(st.dictionaries(st.text(max_size=6), plain, max_size=8))
@settings(max_examples=300)
def test_random_maps_only_raise_codec_error(body):
    for extra in ({}, {"v": SCHEMA_VERSION}, {"v": SCHEMA_VERSION, "t": "sense"}, {"v": 1, "t": "cmd"}):
        try:
            decode(msgpack.packb({**body, **extra}))
        except CodecError:
            pass


def test_cmd_carries_goals_and_potentials_per_command_and_defaults_to_none():
    c = Cmd(tick=4, command=1, r_g=-1.0, performed=False, verdicts=[False, True], goals=[-1.0, 0.0],
            potentials=[[0.5, 0.25], [1.0, 2.0]])
    assert decode(encode(c)) == c
    old = decode(msgpack.packb({"v": SCHEMA_VERSION, "t": "cmd", "tick": 3, "command": 1, "r_g": -1.0,
                                "performed": False}))
    assert old.goals == [] and old.potentials == [] and old.verdicts == []


def test_rejections_say_why():
    good = {"v": SCHEMA_VERSION, "t": "cmd", "tick": 3, "command": 1, "r_g": -1.0, "performed": False}
    decode(msgpack.packb(good))
    cases = [
        ({**good, "v": 99}, "schema version"),
        ({**good, "t": "nope"}, "unknown message type"),
        ({k: v for k, v in good.items() if k != "r_g"}, "missing field 'r_g'"),
        ({**good, "tick": -1}, "tick >= 0"),
        ({**good, "command": "1"}, "expected int"),
        ({**good, "performed": 1}, "expected bool"),
        ({**good, "extra": 1}, "unknown field"),
        ({**good, "r_g": math.inf}, "finite"),
        ({**good, "goals": [0.0, "x"]}, r"goals\[1\]': expected number"),
        ({**good, "goals": 1.0}, "'goals': expected list of numbers"),
        ({**good, "potentials": [[0.0, 1.0], [2.0]]}, r"potentials\[1\]: expected \[number, number\]"),
        ({**good, "potentials": [[0.0, math.nan]]}, "finite"),
    ]
    for body, why in cases:
        with pytest.raises(CodecError, match=why):
            decode(msgpack.packb(body))
    with pytest.raises(CodecError, match="expected a 'act'"):
        decode(msgpack.packb(good), expect=Act)
    # a sense's readings: a map of named fields here, their values checked once where read
    sense = {"v": 1, "t": "sense", "tick": 0, "robot": "r", "phase": 0}
    with pytest.raises(CodecError, match="'readings': expected map"):
        decode(msgpack.packb({**sense, "readings": [1.0]}))
    with pytest.raises(CodecError, match="keys must be str"):
        decode(msgpack.packb({**sense, "readings": {b"a": 2.0}}))
    assert decode(msgpack.packb({**sense, "readings": {"a": [[1.0, math.nan]]}})).readings["a"][0][0] == 1.0
    with pytest.raises(CodecError, match="leg"):
        decode(msgpack.packb({"v": 1, "t": "fault", "tick": 0, "leg": 7, "direction": "h", "disabled": True}))
    with pytest.raises(CodecError, match="not msgpack"):
        decode(b"\xc1")
    with pytest.raises(CodecError, match="bytes"):
        decode("text")  # type: ignore[arg-type]
