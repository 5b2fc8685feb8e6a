"""Checkpoint files: round trip, atomic replacement, and refusal of bad files."""
import os
import subprocess
import sys
from pathlib import Path

import zlib

import msgpack
import numpy as np
import pytest

from dacs_bus import checkpoint as ck
from dacs_bus.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from services.abm.learner import TDLearner, TDParams
from services.abm.protocol import Outcome

STATE = {"q": b"\x00\x01" * 100, "n": 3, "nested": {"a": [1, 2.5, None]}, 7: "int key"}


def test_round_trip(tmp_path):
    p = tmp_path / "sub" / "ck.msgpack"
    save_checkpoint(p, STATE, {"tick": 42})
    state, meta = load_checkpoint(p)
    assert state == STATE and meta == {"tick": 42}
    assert [f.name for f in p.parent.iterdir()] == ["ck.msgpack"]    # no temp left


def test_learner_state_through_checkpoint(tmp_path):
    L = TDLearner(TDParams(), n_actions=625, seed=3)
    s = (0,) * 16
    for i in range(50):
        u = L.act(0, s)
        w = (i % 3,) * 16
        L.update(s, u, w, [Outcome(0, -1.0 if i % 4 == 0 else -2.0, i % 4 == 0), Outcome(1, -2.0, False)])
        s = w
    save_checkpoint(tmp_path / "l.ck", L.state_dict(), {"tick": 50})
    state, _ = load_checkpoint(tmp_path / "l.ck")
    L2 = TDLearner.from_state_dict(state)
    assert [L.act(0, s) for _ in range(20)] == [L2.act(0, s) for _ in range(20)]
    assert np.array_equal(L.evaluations(1, s), L2.evaluations(1, s))


def test_failure_during_write_keeps_old_file(tmp_path, monkeypatch):
    p = tmp_path / "ck"
    save_checkpoint(p, {"v": "old"}, {})
    def boom(*a, **k):
        raise OSError("disk on fire")
    monkeypatch.setattr(ck.os, "fsync", boom)
    with pytest.raises(CheckpointError, match="disk on fire"):
        save_checkpoint(p, {"v": "new" * 1000}, {})
    monkeypatch.undo()
    assert load_checkpoint(p)[0] == {"v": "old"}
    assert sorted(f.name for f in tmp_path.iterdir()) == ["ck"]    # temp removed


def test_crash_before_rename_keeps_old_file(tmp_path):
    """A process killed between writing the temp file and the rename."""
    p = tmp_path / "ck"
    save_checkpoint(p, {"v": "old"}, {"tick": 1})
    code = (
        "import os, sys\n"
        "from dacs_bus import checkpoint as ck\n"
        "ck.os.replace = lambda *a: os._exit(3)\n"
        f"ck.save_checkpoint({str(p)!r}, {{'v': 'new'}}, {{'tick': 2}})\n"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).parents[2])
    assert r.returncode == 3
    leftovers = [f for f in tmp_path.iterdir() if f.name != "ck"]
    assert leftovers                                     # the killed writer's temp file
    assert load_checkpoint(p) == ({"v": "old"}, {"tick": 1})


def test_every_truncation_is_refused(tmp_path):
    good = tmp_path / "good"
    save_checkpoint(good, STATE, {"tick": 9})
    raw = good.read_bytes()
    bad = tmp_path / "bad"
    for n in range(len(raw)):
        bad.write_bytes(raw[:n])
        with pytest.raises(CheckpointError, match="bad"):
            load_checkpoint(bad)


def test_corruption_wrong_format_and_version(tmp_path):
    good = tmp_path / "good"
    save_checkpoint(good, STATE, {})
    raw = bytearray(good.read_bytes())
    raw[-5] ^= 0xFF
    (tmp_path / "flip").write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="CRC"):
        load_checkpoint(tmp_path / "flip")
    (tmp_path / "foreign").write_bytes(msgpack.packb({"format": "other", "version": 1}))
    with pytest.raises(CheckpointError, match="not a"):
        load_checkpoint(tmp_path / "foreign")
    body = zlib.compress(msgpack.packb({"meta": {}, "state": {}}))
    header = msgpack.packb({"format": ck.FORMAT, "version": 99, "length": len(body),
                            "crc32": 0})
    (tmp_path / "v99").write_bytes(header + body)
    with pytest.raises(CheckpointError, match="version 99"):
        load_checkpoint(tmp_path / "v99")
    (tmp_path / "garbage").write_bytes(os.urandom(64))
    with pytest.raises(CheckpointError):
        load_checkpoint(tmp_path / "garbage")
    with pytest.raises(CheckpointError, match="missing"):
        load_checkpoint(tmp_path / "missing")


def test_unserialisable_state_is_refused(tmp_path):
    with pytest.raises(CheckpointError, match="not serialisable"):
        save_checkpoint(tmp_path / "x", {"a": object()}, {})
    assert not list(tmp_path.iterdir())
