"""Recording a real run to MCAP and replaying it (deploy/tools/recording.py, deploy/tools/replay.py)."""
from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path

import msgpack
import pytest
import zenoh
from mcap.reader import make_reader
from mcap.writer import Writer

from dacs_bus.codec import Act, decode, encode, parse_encoding
from dacs_bus.config import router_config
from deploy.security import open_client
from deploy.run.netutil import free_port
from deploy.tools.recording import Scan, read_messages
from deploy.tools.replay import replay_level

from .conftest import DACS, dacs, wait_for

pytestmark = pytest.mark.bus
ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "deploy" / "paper.toml"
TICKS = 300


@pytest.fixture(scope="module")
def paper_recording(tmp_path_factory):
    """One paper run of 300 ticks (the fault at tick 150) recorded by ``dacs up --record``."""
    import subprocess

    out = tmp_path_factory.mktemp("rec") / "run"
    args = ["up", PAPER, "--ticks", TICKS, "--out", out, "--port", free_port(), "--quiet", "--record"]
    r = subprocess.run(DACS + [str(a) for a in args], capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    return out / "recording.mcap"


def test_the_recording_opens_with_the_mcap_reader(paper_recording):
    with open(paper_recording, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        chans = {c.topic: c for c in summary.channels.values()}
        for key in ("dacs/r0/world/sense", "dacs/r0/world/act", "dacs/r0/locomotion/cmd",
                    "dacs/r0/locomotion/report", "dacs/r0/gait/report"):
            c = chans[key]
            assert counts[c.id] >= TICKS, key  # every tick (a resend may add one)
            topic = key.rsplit("/", 1)[1]
            assert c.message_encoding == "msgpack"
            assert c.metadata["zenoh_encoding"] == f"application/msgpack;dacs/{topic}/v1"  # as published
            assert summary.schemas[c.schema_id].name == f"dacs/{topic}/v1"
        rows = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["dacs/r0/locomotion/telemetry/json"])]
        assert rows and all("r_t" in r["data"] for r in rows)  # Foxglove plots .data.r_t
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    levels = json.loads(meta["dacs.deployment"]["levels"])
    assert {(s["robot"], s["level"], s["plugin"]) for s in levels} == {("r0", "locomotion", "locomotion"),
                                                                       ("r0", "gait", "gait")}
    # the recorder was alive before tick 0: the first sense in the file is tick 0
    first = next(m for m in read_messages(paper_recording) if m.key == "dacs/r0/world/sense")
    assert decode(first.data).tick == 0


def test_a_recorded_paper_run_replays_identically(paper_recording):
    r = dacs("replay", paper_recording, "--level", "r0/locomotion", timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip() == f"r0/locomotion: identical ({TICKS} ticks)"
    g = replay_level(paper_recording, "r0", "gait")  # the same call, in this process
    assert g.identical and g.ticks == TICKS and g.complete


def test_replay_catches_a_changed_parameter_and_a_tampered_record(paper_recording, tmp_path):
    r = dacs("replay", paper_recording, "--level", "r0/locomotion", "--set", "locomotion.R_high=2.5", timeout=120,
             cwd=ROOT)
    assert r.returncode == 1 and "differs at tick" in r.stdout, r.stdout + r.stderr
    # the same file with one act changed: the replayed level's act of that tick differs
    tampered = tmp_path / "tampered.mcap"
    with open(paper_recording, "rb") as f, open(tampered, "wb") as g:
        reader, w = make_reader(f), Writer(g)
        w.start("dacs", "test")
        schemas, channels = {}, {}
        for m in reader.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        for schema, ch, msg in reader.iter_messages(log_time_order=False):
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if ch.id not in channels:
                channels[ch.id] = w.register_channel(ch.topic, ch.message_encoding,
                                                     schemas.get(ch.schema_id, 0), ch.metadata)
            data = msg.data
            if ch.topic == "dacs/r0/world/act":
                a = decode(data, Act)
                if a.tick == 200:
                    data = encode(Act(tick=200, robot="r0", action=[(x + 1) % 5 for x in a.action]))
            w.add_message(channels[ch.id], msg.log_time, data, msg.publish_time, msg.sequence)
        w.finish()
    res = replay_level(tampered, "r0", "locomotion")
    assert res.difference is not None and res.difference.tick == 200 and res.ticks == 200
    assert "action: recorded" in res.difference.describe()


def test_a_killed_recorder_leaves_a_file_that_replays_up_to_the_kill(up_factory, tmp_path):
    up = up_factory(PAPER, "--ticks", 100000, "--record")
    path = up.out / "recording.mcap"

    def client():
        try:
            return open_client(up.endpoint)
        except ConnectionError:
            return None
    s = wait_for(client, timeout=60, what="the supervisor's router")
    try:
        def recorder_pid():
            for rep in s.get("dacs/_svc/recorder/health", timeout=2.0):
                if rep.ok:
                    assert str(rep.ok.encoding) == "application/msgpack;dacs/health/v1"
                    return msgpack.unpackb(rep.ok.payload.to_bytes(), raw=False)["pid"]
        pid = wait_for(recorder_pid, timeout=60, what="the recorder's health reply")

        def senses():
            try:
                return sum(1 for m in read_messages(path) if m.key == "dacs/r0/world/sense")
            except Exception:
                return 0
        wait_for(lambda: senses() >= 50, timeout=60, what="a flushed chunk with 50 ticks")
        os.kill(pid, signal.SIGKILL)
    finally:
        s.close()
    assert up.proc.wait(timeout=30) == 1  # a recording run stops when its recorder dies
    assert "recorder exited with -9" in up.output()
    scan = Scan()
    ticks = [decode(m.data).tick for m in read_messages(path, scan) if m.key == "dacs/r0/world/sense"]
    assert not scan.complete and scan.error  # no summary, no footer
    ticks = sorted(set(ticks))
    assert ticks == list(range(len(ticks))) and len(ticks) >= 50  # every tick up to the last whole chunk
    r = replay_level(path, "r0", "locomotion")
    assert r.difference is None and not r.complete and "cut short" in r.note
    # the levels' outputs of the last ticks may be in the lost chunk: the recorder writes what
    # arrives in the order it arrives, and on a loaded machine a level's cmd(t) can come after
    # the world's sense(t + 3) (seen). Replay runs to the first tick it lacks a message of.
    assert 50 <= r.ticks <= len(ticks)


def test_bus_replay_republishes_every_message_for_a_subscriber(paper_recording):
    port = free_port()
    router = zenoh.open(router_config(port).to_zenoh())
    got, lock = [], threading.Lock()
    try:
        s = open_client(f"tcp/127.0.0.1:{port}")

        def cb(smp):
            with lock:
                got.append((str(smp.key_expr), str(smp.encoding), smp.payload.to_bytes()))

        sub = s.declare_subscriber("dacs/**", cb)
        r = dacs("replay", paper_recording, "--bus", "--speed", "max", "--connect", f"tcp/127.0.0.1:{port}",
                 timeout=120, cwd=ROOT)
        assert r.returncode == 0, r.stdout + r.stderr
        recorded = [(m.key, m.encoding, m.data) for m in read_messages(paper_recording)]
        assert r.stdout.strip().endswith(f"{len(recorded)} messages republished from {paper_recording}")
        wait_for(lambda: len(got) >= len(recorded), timeout=30, what="every republished message")
        sub.undeclare()
        s.close()
    finally:
        router.close()
    assert sorted(got) == sorted(recorded)
    assert {parse_encoding(e)[1] for _, e, _ in got} >= {"sense", "act", "cmd", "report", "telemetry"}
