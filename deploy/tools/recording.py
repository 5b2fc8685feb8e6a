"""Recording the bus to MCAP: ``dacs record`` and ``dacs up --record``.

Layout of a recording (``mcap`` package, zstd chunks):

* one channel per (key expression, Zenoh encoding): topic = the key, message
  encoding ``msgpack`` for dacs payloads, the schema named
  ``dacs/<type>/v<version>`` (a JSON Schema of the map, from the codec's field
  specs: msgpack's data model is JSON's), channel metadata ``zenoh_encoding``;
  a sample of a foreign encoding gets its own channel, its encoding as is;
* every telemetry message also on ``<key>/json`` (encoding ``json``, schema
  ``dacs/telemetry/v1``), so Foxglove can plot ``.data.<field>``;
* metadata ``dacs.recording`` (what was subscribed, by whom) and, from
  ``dacs up --record``, ``dacs.deployment`` (the deployment and every level's
  spec: plugin, params, seed, neighbours), with each ``--init`` checkpoint as an
  attachment ``init/<robot>.<level>.ckpt``, so ``dacs replay`` needs the file only.

The lockstep never waits for the recorder: Zenoh's receiving thread only
appends ``(key, encoding, bytes, time)`` to a queue; a writer thread drains
it into the MCAP writer and closes the open chunk every ``flush_s`` seconds.
A recorder killed with SIGKILL leaves the chunks written so far: the file has
no summary or footer, :func:`read_messages` reads it linearly up to the last
whole record (``mcap.reader.make_reader`` then falls back to the same linear
scan), and what is lost is the open chunk: at most ``flush_s`` of traffic.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from mcap.data_stream import ReadDataStream
from mcap.records import Attachment, Channel, Footer, Message, Metadata
from mcap.stream_reader import StreamReader, read_magic
from mcap.writer import CompressionType, Writer

from dacs_bus import codec, keys
from dacs_bus.codec import CodecError, Telemetry, decode, parse_encoding
from dacs_bus.service import Service

log = logging.getLogger("dacs.recording")

PROFILE = "dacs"
FLUSH_S = 1.0  # the open chunk is written at least this often: a kill loses at most this much
CHUNK_SIZE = 1 << 20
JSON_SUFFIX = "/json"
META_RECORDING = "dacs.recording"
META_DEPLOYMENT = "dacs.deployment"
INIT_ATTACHMENT = "init/{robot}.{level}.ckpt"

_JSON_TYPES = {
    "int": {"type": "integer"}, "tick": {"type": "integer", "minimum": 0}, "float": {"type": "number"},
    "bool": {"type": "boolean"}, "str": {"type": "string"},
    "ints": {"type": "array", "items": {"type": "integer"}},
    "bools": {"type": "array", "items": {"type": "boolean"}},
    "floats": {"type": "array", "items": {"type": "number"}},
    "pairs": {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 2,
                                         "maxItems": 2}},
    "map": {"type": "object"}, "fields": {"type": "object"}, "any": {},
}


def json_schema(type_name: str) -> dict:
    """The JSON Schema of a dacs message type's map, from its codec field specs."""
    cls = codec.message_class(type_name)
    props = {"v": {"const": codec.SCHEMA_VERSION}, "t": {"const": type_name}}
    required = ["v", "t"]
    for f in dataclasses.fields(cls):
        props[f.name] = _JSON_TYPES[cls.SPEC[f.name]]
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            required.append(f.name)
    return {"title": codec.schema_of(type_name), "type": "object", "properties": props, "required": required,
            "additionalProperties": False}


def _mcap_message_encoding(mime: str) -> str:
    return {"application/msgpack": "msgpack", "application/json": "json", "text/json": "json"}.get(mime, mime)


class RecordingWriter:
    """An MCAP file of bus samples (no threads, no Zenoh): channels and schemas
    made on first sight, telemetry copied to its JSON channel."""

    def __init__(self, path: str | Path, chunk_size: int = CHUNK_SIZE):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")
        self._w = Writer(self._f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._w.start(profile=PROFILE, library="dacs")
        self._f.flush()  # a file killed before its first chunk still opens
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._seq: dict[int, int] = {}
        self.messages = 0
        self.json_rejects = 0  # telemetry that did not decode (the msgpack copy is kept)

    def _schema(self, type_name: str | None, version: int | None) -> int:
        if type_name is None or codec.message_class(type_name) is None or version != codec.SCHEMA_VERSION:
            return 0
        name = codec.schema_of(type_name, version)
        sid = self._schemas.get(name)
        if sid is None:
            data = json.dumps(json_schema(type_name), sort_keys=True).encode()
            sid = self._schemas[name] = self._w.register_schema(name, "jsonschema", data)
        return sid

    def _channel(self, key: str, encoding: str) -> int:
        cid = self._channels.get((key, encoding))
        if cid is None:
            mime, t, v = parse_encoding(encoding)
            meta = {"zenoh_encoding": encoding, "key_expr": key}
            if t is not None:
                meta.update(schema=codec.schema_of(t, v), schema_version=str(v))
            cid = self._channels[(key, encoding)] = self._w.register_channel(
                key, _mcap_message_encoding(mime), self._schema(t, v), meta)
        return cid

    def _json_channel(self, key: str) -> int:
        cid = self._channels.get((key, "json"))
        if cid is None:
            cid = self._channels[(key, "json")] = self._w.register_channel(
                key + JSON_SUFFIX, "json", self._schema("telemetry", codec.SCHEMA_VERSION),
                {"key_expr": key, "copy_of": key, "schema": codec.schema_of("telemetry")})
        return cid

    def _add(self, cid: int, t_ns: int, data: bytes) -> None:
        n = self._seq.get(cid, 0)
        self._seq[cid] = n + 1
        self._w.add_message(cid, log_time=t_ns, data=data, publish_time=t_ns, sequence=n)
        self.messages += 1

    def write(self, key: str, encoding: str, data: bytes, t_ns: int) -> None:
        self._add(self._channel(key, encoding), t_ns, data)
        if key.endswith("/telemetry"):
            try:
                m = decode(data, Telemetry)
            except CodecError:
                self.json_rejects += 1
                return
            body = {"v": codec.SCHEMA_VERSION, "t": "telemetry", "tick": m.tick, "data": m.data}
            self._add(self._json_channel(key), t_ns, json.dumps(body).encode())

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._w.add_metadata(name, {k: str(v) for k, v in data.items()})

    def attach(self, name: str, data: bytes, media_type: str = "application/octet-stream") -> None:
        t = time.time_ns()
        self._w.add_attachment(create_time=t, log_time=t, name=name, media_type=media_type, data=data)

    def flush(self) -> None:
        """Write the open chunk and flush the file (what a kill would lose so far)."""
        self._w.flush()

    def close(self) -> None:
        if not self._f.closed:
            self._w.finish()
            self._f.close()


class Recorder:
    """A :class:`RecordingWriter` fed through a queue by a writer thread.
    :meth:`put` is what Zenoh's receiving thread calls: an append, nothing more."""

    def __init__(self, path: str | Path, flush_s: float = FLUSH_S, chunk_size: int = CHUNK_SIZE):
        self.writer = RecordingWriter(path, chunk_size)
        self.flush_s = flush_s
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self.put = self._q.put  # (key, encoding, bytes, t_ns), or None to stop
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        self._thread.start()

    def sample(self, sample) -> None:
        """A Zenoh subscriber callback (runs in Zenoh's thread)."""
        self.put((str(sample.key_expr), str(sample.encoding), sample.payload.to_bytes(), time.time_ns()))

    def _run(self) -> None:
        w, get = self.writer, self._q.get
        next_flush = time.monotonic() + self.flush_s
        try:
            while True:
                try:
                    item = get(timeout=max(0.0, next_flush - time.monotonic()))
                except queue.Empty:
                    item = ()
                if item is None:
                    return
                if item:
                    w.write(*item)
                if time.monotonic() >= next_flush:
                    w.flush()
                    next_flush = time.monotonic() + self.flush_s
        except BaseException as e:  # a full disk: say so at close, keep Zenoh's thread out of it
            self.error = e
            log.exception("recorder: writing %s failed", w.path)

    def close(self) -> int:
        """Write what is queued, finish the file (summary, footer); the messages written."""
        self._q.put(None)
        self._thread.join()
        self.writer.close()
        if self.error is not None:
            raise RuntimeError(f"recording {self.writer.path} failed") from self.error
        return self.writer.messages


# --- reading


class RecordingError(ValueError):
    """A file that is not a recording."""


@dataclass
class RecordedMessage:
    key: str
    encoding: str  # the Zenoh encoding it was published with
    data: bytes
    log_time: int
    channel_topic: str


@dataclass
class Scan:
    """What :func:`read_messages` found: complete (footer read) or cut short, and why."""

    complete: bool = False
    error: str | None = None
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    messages: int = 0


def read_messages(path: str | Path, scan: Scan | None = None, json_copies: bool = False
                  ) -> Iterator[RecordedMessage]:
    """The messages of a recording in file order (the order they were received), read
    linearly, so a file whose recorder was killed yields every whole chunk; ``scan``
    collects metadata and attachments and says whether the file was complete."""
    scan = scan if scan is not None else Scan()
    channels: dict[int, Channel] = {}

    with open(path, "rb") as f:
        try:
            read_magic(ReadDataStream(f))
        except Exception as e:  # InvalidMagic, EndOfFile
            raise RecordingError(f"{path}: not an MCAP file ({type(e).__name__}: {e})") from None
        f.seek(0)
        try:
            for rec in StreamReader(f, skip_magic=False).records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is None:
                        continue
                    if ch.topic.endswith(JSON_SUFFIX) and "copy_of" in ch.metadata and not json_copies:
                        continue
                    scan.messages += 1
                    yield RecordedMessage(ch.metadata.get("key_expr", ch.topic),
                                          ch.metadata.get("zenoh_encoding", ch.message_encoding), rec.data,
                                          rec.log_time, ch.topic)
                elif isinstance(rec, Metadata):
                    scan.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment):
                    scan.attachments[rec.name] = bytes(rec.data)
                elif isinstance(rec, Footer):
                    scan.complete = True
        except Exception as e:  # a cut-off tail: EndOfFile, a short chunk, a bad record
            scan.error = f"{type(e).__name__}: {e}"


# --- on the bus


def recorder_alive(name: str) -> str:
    """The liveliness token of a recorder service (the world waits for it before tick 0)."""
    return keys.service_alive(name)


def background_priority(nice: int = 10) -> None:
    """Let the lockstep go first: this process (and the threads it starts from here on,
    Zenoh's too) runs SCHED_BATCH at ``nice``, so on a busy machine the recorder's
    wake-ups wait for the lockstep's, not the other way round (``short_slice`` leaves
    batch threads alone); its queue absorbs the delay. Best effort."""
    try:
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    except (AttributeError, OSError):
        pass
    try:
        os.nice(nice)
    except OSError:
        pass


@dataclass
class RecorderSpec:
    path: str
    name: str = "recorder"
    keyexpr: str = "dacs/**"
    metadata: dict = field(default_factory=dict)  # name -> {str: str}
    attachments: dict = field(default_factory=dict)  # attachment name -> a file to copy in
    flush_s: float = FLUSH_S
    nice: int = 10


def start_recording(session, spec: RecorderSpec):
    """Subscribe ``spec.keyexpr`` on ``session`` into a new recording; (recorder, subscriber).
    The subscriber's callback runs in Zenoh's thread and only queues the sample."""
    import zenoh

    rec = Recorder(spec.path, flush_s=spec.flush_s)
    w = rec.writer
    w.metadata(META_RECORDING, {"keyexpr": spec.keyexpr, "recorder": spec.name,
                                "started_unix_ns": str(time.time_ns()),
                                "schema": codec.schema_of("<type>"), "mime": codec.MIME})
    for name, data in spec.metadata.items():
        w.metadata(name, data)
    for name, src in spec.attachments.items():
        w.attach(name, Path(src).read_bytes())
    sub = session.declare_subscriber(spec.keyexpr, zenoh.handlers.Callback(rec.sample, indirect=False))
    return rec, sub


class RecorderService(Service):
    """``dacs up --record``: a service that records the bus from before tick 0 (its
    token is in the world's ``await_alive``) until it is stopped, last of all."""

    def __init__(self, spec: RecorderSpec, bus):
        background_priority(spec.nice)  # before any thread starts: they all inherit it
        super().__init__(spec.name, bus, level="recorder")
        self.spec = spec
        self.rec: Recorder | None = None
        self._sub = None

    def open(self) -> None:
        super().open()
        self.rec, self._sub = start_recording(self.session, self.spec)
        self.declare_alive(recorder_alive(self.spec.name))

    def main(self) -> int:
        while not self.stopping.wait(0.2):
            pass
        return 0

    def on_stop(self) -> None:
        if self._sub is not None:
            self._sub.undeclare()  # waits for a callback running: nothing is queued after
            self._sub = None
        if self.rec is not None:
            n = self.rec.close()
            cpu = time.process_time()
            log.info("%s: %d messages in %s; %.2f s of CPU in all (%.0f us a message)", self.name, n,
                     self.spec.path, cpu, 1e6 * cpu / max(n, 1))
            self.rec = None


def deployment_metadata(dep, level_specs: list[dict], world_spec: dict) -> tuple[dict, dict]:
    """(metadata, attachments) of a ``dacs up --record`` run: the deployment and every
    level's spec as JSON strings, and the ``--init`` checkpoints to attach."""
    levels, attachments = [], {}
    for s in level_specs:
        s = dict(s)
        init = s.pop("init_from", None)
        s.pop("out_dir", None)
        if init:
            name = INIT_ATTACHMENT.format(robot=s["robot"], level=s["level"])
            attachments[name] = init
            s["init_attachment"] = name
        levels.append(s)
    world = {k: v for k, v in world_spec.items() if k not in ("out_dir", "await_alive")}
    meta = {META_DEPLOYMENT: {"name": dep.name, "file": str(dep.path), "seed": str(dep.seed),
                              "ticks": str(dep.ticks), "levels": json.dumps(levels, sort_keys=True),
                              "world": json.dumps(world, sort_keys=True)}}
    return meta, attachments
