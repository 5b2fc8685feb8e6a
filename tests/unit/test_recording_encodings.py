"""The Zenoh encodings that name every dacs payload (codec.encoding_of / encoding_for_key)."""
from dacs_bus import keys
from dacs_bus.codec import SCHEMA_VERSION, encoding_for_key, encoding_of, parse_encoding


def test_every_published_key_names_its_message_type():
    cases = {keys.sense("r0"): "sense", keys.act("r0"): "act", keys.fault("r0"): "fault",
             keys.reset("r0"): "reset", keys.cmd("r0", "locomotion"): "cmd", keys.report("r0", "gait"): "report",
             keys.telemetry("r0", "gait"): "telemetry", keys.world_done("world"): "done",
             keys.health("r0.gait"): "health", keys.policy("r0", "locomotion"): "policy"}
    for key, t in cases.items():
        assert encoding_for_key(key) == f"application/msgpack;dacs/{t}/v{SCHEMA_VERSION}", key


def test_keys_outside_the_scheme_have_none():
    assert encoding_for_key("bench/raw/sense") is None
    assert encoding_for_key("dacs/r0/locomotion/alive") is None


def test_parse_encoding_round_trip_and_foreign_schemas():
    assert parse_encoding(encoding_of("cmd")) == ("application/msgpack", "cmd", SCHEMA_VERSION)
    assert parse_encoding("zenoh/bytes") == ("zenoh/bytes", None, None)
    assert parse_encoding("application/json;other/thing") == ("application/json", None, None)
    assert parse_encoding("application/msgpack;dacs/cmd/vx") == ("application/msgpack", None, None)
