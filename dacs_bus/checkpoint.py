"""Atomic, versioned checkpoint files: a magic header, then zlib-compressed msgpack.

A checkpoint is written to a temporary file in the same folder, flushed,
fsync'ed and renamed over the old one (``os.replace`` is atomic on POSIX),
then the folder is fsync'ed: a crash at any point leaves either the old file
or the new one, never a half-written file.
"""
from __future__ import annotations

import os
import tempfile
import zlib
from pathlib import Path

import msgpack

FORMAT = "dacs-checkpoint"
VERSION = 1
MAGIC = b"DACSCKPT\x01"  # learned tables are mostly their initial value: zlib makes them ~50x smaller


class CheckpointError(RuntimeError):
    """A checkpoint file that cannot be used (names the file and the problem)."""


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    dfd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


def save_checkpoint(path: str | os.PathLike, state: dict, meta: dict | None = None) -> None:
    body = {"format": FORMAT, "version": VERSION, "meta": dict(meta or {}), "state": state}
    atomic_write_bytes(path, MAGIC + zlib.compress(msgpack.packb(body, use_bin_type=True), 1))


def load_checkpoint(path: str | os.PathLike) -> tuple[dict, dict]:
    """Return ``(state, meta)``; raise :class:`CheckpointError` on anything wrong."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise CheckpointError(f"{path}: cannot read: {e}") from None
    if not raw.startswith(MAGIC):
        raise CheckpointError(f"{path}: not a {FORMAT} file (bad header)")
    try:
        body = msgpack.unpackb(zlib.decompress(raw[len(MAGIC):]), raw=False, strict_map_key=False)
    except Exception as e:
        raise CheckpointError(f"{path}: not a checkpoint (corrupt or truncated): {e}") from None
    if not isinstance(body, dict) or body.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a {FORMAT} file")
    if body.get("version") != VERSION:
        raise CheckpointError(f"{path}: format version {body.get('version')!r}, expected {VERSION}")
    if not isinstance(body.get("state"), dict):
        raise CheckpointError(f"{path}: field 'state': expected a map")
    return body["state"], body.get("meta") or {}
