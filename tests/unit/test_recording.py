"""Recording and replay without the bus: the MCAP layout, a cut-off file, level replay."""
from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from dacs_bus import keys
from dacs_bus.checkpoint import save_checkpoint
from dacs_bus.codec import Act, Report, Sense, Telemetry, decode, encode, encoding_for_key
from dacs_bus.level_core import LevelCore
from dacs_bus.readings import Motion, Readings
from dacs_bus.stepper import LevelStepper
from deploy.tools.recording import (META_DEPLOYMENT, Recorder, RecordingError, RecordingWriter, Scan, json_schema,
                              read_messages)
from deploy.tools.replay import ReplayError, replay_level
from services.levels.scripted import FixedCommander, ScriptedController

LEVELS = [{"robot": "r0", "level": "ctl", "plugin": "scripted", "params": {}, "seed": 3, "above": "top",
           "below": None, "checkpoint_every": 0},
          {"robot": "r0", "level": "top", "plugin": "commander", "params": {"command": 2}, "seed": 4, "above": None,
           "below": "ctl", "checkpoint_every": 0}]


def _readings(t: int) -> dict:
    return Readings(force=((1.0, 0.0),) * 4, force_q=((1, 0),) * 4, pos=((0.01, 0.01),) * 4,
                    motion=Motion(forward=0.001 * (t % 7), yaw=0.0)).to_wire()


def record_chain(path, ticks: int, tamper: tuple[str, int] | None = None, chunk_size: int = 1 << 20,
                 init: Path | None = None) -> int:
    """A two-level chain stepped as ``dacs run`` steps it, every message written to a
    recording as the recorder writes bus samples; ``tamper``: change one (key, tick);
    ``init``: ctl starts from that checkpoint, attached as ``dacs up --record`` does."""
    w = RecordingWriter(path, chunk_size=chunk_size)
    levels = json.loads(json.dumps(LEVELS))
    if init is not None:
        levels[0]["init_attachment"] = "init/r0.ctl.ckpt"
        w.attach("init/r0.ctl.ckpt", init.read_bytes())
    w.metadata(META_DEPLOYMENT, {"name": "chain", "levels": json.dumps(levels), "world": "{}"})
    ctl = LevelStepper(LevelCore(ScriptedController({}, 3), "r0", "ctl", None, 0, init_from=init), above="top")
    top = LevelStepper(LevelCore(FixedCommander({"command": 2}, 4), "r0", "top", None, 0), below="ctl")
    t_ns = 1_000_000_000

    def put(key, msg):
        nonlocal t_ns
        if tamper == (key, msg.tick) and isinstance(msg, Report):
            msg = Report(tick=msg.tick, cost=msg.cost + 0.5)
        w.write(key, encoding_for_key(key), encode(msg), t_ns)
        t_ns += 1000

    for t in range(ticks):
        sense = Sense(tick=t, robot="r0", phase=0, readings=_readings(t))
        put(keys.sense("r0"), sense)
        ctl.put(sense)
        top.put(sense)
        a = ctl.advance()
        put(keys.act("r0"), a.down)
        put(keys.report("r0", "ctl"), a.report)
        top.put(a.report)
        c = top.advance()
        put(keys.cmd("r0", "ctl"), c.down)
        put(keys.report("r0", "top"), c.report)
        ctl.put(c.down)
        row = top.advance().row
        put(keys.telemetry("r0", "top"), Telemetry(tick=t, data=row))
        ctl.advance()
    w.close()
    return w.messages


def test_channels_schemas_and_the_json_copy_of_telemetry(tmp_path):
    p = tmp_path / "chain.mcap"
    record_chain(p, 20)
    with open(p, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        chans = {c.topic: c for c in summary.channels.values()}
        assert chans["dacs/r0/world/sense"].message_encoding == "msgpack"
        assert summary.schemas[chans["dacs/r0/ctl/cmd"].schema_id].name == "dacs/cmd/v1"
        assert chans["dacs/r0/ctl/cmd"].metadata["zenoh_encoding"] == "application/msgpack;dacs/cmd/v1"
        js = chans["dacs/r0/top/telemetry/json"]
        assert js.message_encoding == "json"
        rows = [json.loads(m.data) for _, c, m in r.iter_messages(topics=[js.topic])]
        assert [x["tick"] for x in rows] == list(range(20)) and rows[0]["data"]["command"] == 2
        assert summary.statistics.channel_message_counts[chans["dacs/r0/world/act"].id] == 20
    # read_messages skips the JSON copies by default: every message once, as published
    got = list(read_messages(p))
    assert len(got) == 20 * 6 and {m.encoding for m in got if m.key.endswith("/act")} == {
        "application/msgpack;dacs/act/v1"}
    assert decode(got[1].data, Act).tick == 0


def test_json_schema_follows_the_codec_spec():
    s = json_schema("cmd")
    assert s["title"] == "dacs/cmd/v1"
    assert set(s["required"]) == {"v", "t", "tick", "command", "r_g", "performed"}
    assert s["properties"]["verdicts"] == {"type": "array", "items": {"type": "boolean"}}


def test_replay_of_each_level_is_identical(tmp_path):
    p = tmp_path / "chain.mcap"
    record_chain(p, 50)
    for level in ("ctl", "top"):
        r = replay_level(p, "r0", level)
        assert r.identical and r.ticks == 50 and r.complete, (level, r)


def test_replay_finds_a_tampered_record_and_a_changed_parameter(tmp_path):
    p = tmp_path / "chain.mcap"
    record_chain(p, 50, tamper=("dacs/r0/top/report", 31))
    r = replay_level(p, "r0", "top")
    assert not r.identical and r.difference.tick == 31 and r.ticks == 31
    assert "cost: recorded" in r.difference.describe()
    assert replay_level(p, "r0", "ctl").identical  # the tampered report is not ctl's output
    p2 = tmp_path / "clean.mcap"
    record_chain(p2, 50)
    r = replay_level(p2, "r0", "top", sets=["top.command=1"])
    assert r.difference.tick == 0 and "command: recorded 2, replayed 1" in r.difference.describe()


def test_replay_errors_name_what_is_missing(tmp_path):
    p = tmp_path / "chain.mcap"
    record_chain(p, 5)
    with pytest.raises(ReplayError, match=r"no level r0/nav .*r0/ctl"):
        replay_level(p, "r0", "nav")
    with pytest.raises(ReplayError, match="refuses the params"):
        replay_level(p, "r0", "top", sets=["top.command=9"])
    bare = tmp_path / "bare.mcap"
    w = RecordingWriter(bare)
    w.close()
    with pytest.raises(ReplayError, match="no deployment recorded"):
        replay_level(bare, "r0", "ctl")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(RecordingError, match="not an MCAP file"):
        list(read_messages(junk))


def test_a_cut_off_file_keeps_every_whole_chunk_and_replays_them(tmp_path):
    p = tmp_path / "chain.mcap"
    n = record_chain(p, 400, chunk_size=4096)
    data = p.read_bytes()
    with pytest.raises(Exception):  # the stock seeking reader needs the footer
        list(make_reader(io.BytesIO(data[: len(data) // 2])).iter_messages())
    last_counts = []
    for frac in (0.25, 0.5, 0.75):
        cut = tmp_path / f"cut{frac}.mcap"
        cut.write_bytes(data[: int(len(data) * frac)])
        scan = Scan()
        ticks = [decode(m.data).tick for m in read_messages(cut, scan) if m.key == "dacs/r0/world/sense"]
        assert not scan.complete and scan.error
        assert ticks == list(range(len(ticks))) and len(ticks) > 0  # a prefix of the run
        last_counts.append(len(ticks))
        r = replay_level(cut, "r0", "top")
        assert r.difference is None and not r.complete and "cut short" in r.note
        assert r.ticks >= len(ticks) - 1
    assert last_counts == sorted(last_counts) and last_counts[-1] < 400
    assert sum(1 for _ in read_messages(p)) == n - 400  # the whole file: every message but the JSON copies


def test_recorder_thread_flushes_chunks_while_running(tmp_path):
    p = tmp_path / "live.mcap"
    rec = Recorder(p, flush_s=0.05)
    for t in range(50):
        rec.put(("dacs/r0/gait/report", encoding_for_key("dacs/r0/gait/report"), encode(Report(tick=t, cost=-1.0)),
                 t + 1))
    import time

    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # the file holds them before close: what a kill would keep
        if sum(1 for _ in read_messages(p)) == 50:
            break
        time.sleep(0.02)
    assert sum(1 for _ in read_messages(p)) == 50
    assert rec.close() == 50
    scan = Scan()
    list(read_messages(p, scan))
    assert scan.complete
    assert decode(next(read_messages(p)).data, Report).cost == -1.0


def test_a_level_started_from_a_checkpoint_replays_from_the_attached_one(tmp_path):
    ck = tmp_path / "r0.ctl.ckpt"
    save_checkpoint(ck, {"plugin": {"n": 3}, "tick": 99, "phase": 0}, {"robot": "r0", "level": "ctl"})
    p = tmp_path / "init.mcap"
    record_chain(p, 30, init=ck)
    ck.unlink()  # the file is all replay needs
    assert replay_level(p, "r0", "ctl").identical
    fresh = tmp_path / "fresh.mcap"
    record_chain(fresh, 30)
    # the same inputs from a fresh start: the script is three steps behind
    assert [m.data for m in read_messages(p) if m.key.endswith("/act")] != \
        [m.data for m in read_messages(fresh) if m.key.endswith("/act")]
