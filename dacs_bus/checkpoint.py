"""Atomic, versioned checkpoint files of a level's whole state.

File layout: a msgpack header map ``{"format": FORMAT, "version": VERSION,
"length": n, "crc32": c}`` followed by the body: the msgpack map ``{"meta":
..., "state": ...}``, zlib-compressed (learned tables are mostly their initial
value: ~50x smaller, so the final checkpoint at a stop is quick), of exactly
``n`` bytes with CRC-32 ``c``. A truncated or corrupted file is detected and
reported, never half-loaded.

Writing is atomic: the bytes go to a temporary file in the same folder, which
is flushed, fsync'ed and renamed over the target with ``os.replace``; then the
folder is fsync'ed. A crash at any point leaves the old file or the new one.
"""
from __future__ import annotations

import os
import tempfile
import zlib
from pathlib import Path
from typing import Any

import msgpack

FORMAT = "dacs.checkpoint"
VERSION = 1
_HEADER_MAX = 4096


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be written or used; the message names the file and the problem."""


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:   # e.g. platforms without directory fds
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def save_checkpoint(path: str | os.PathLike, state: dict, meta: dict | None = None) -> None:
    """Write ``state`` and ``meta`` (msgpack-able plain types) to ``path`` atomically."""
    path = Path(path)
    try:
        body = zlib.compress(msgpack.packb({"meta": dict(meta or {}), "state": state}, use_bin_type=True), 1)
    except (TypeError, ValueError, OverflowError) as e:
        raise CheckpointError(f"{path}: state/meta not serialisable: {e}") from None
    header = msgpack.packb({"format": FORMAT, "version": VERSION, "length": len(body),
                            "crc32": zlib.crc32(body)}, use_bin_type=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(header)
            f.write(body)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(e, OSError):
            raise CheckpointError(f"{path}: cannot write: {e}") from e
        raise
    _fsync_dir(path.parent)


def load_checkpoint(path: str | os.PathLike) -> tuple[dict, dict]:
    """Return ``(state, meta)``; raise :class:`CheckpointError` on a missing,
    foreign, wrong-version, truncated or corrupted file."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise CheckpointError(f"{path}: cannot read: {e}") from None
    if not raw:
        raise CheckpointError(f"{path}: empty file")
    unpacker = msgpack.Unpacker(raw=False, max_buffer_size=_HEADER_MAX)
    unpacker.feed(raw[:_HEADER_MAX])
    try:
        header: Any = unpacker.unpack()
    except Exception as e:
        raise CheckpointError(f"{path}: no checkpoint header (not a checkpoint, or truncated): "
                              f"{type(e).__name__}") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a {FORMAT} file")
    if header.get("version") != VERSION:
        raise CheckpointError(f"{path}: format version {header.get('version')!r}, "
                              f"this code reads version {VERSION}")
    length, crc = header.get("length"), header.get("crc32")
    if not isinstance(length, int) or not isinstance(crc, int):
        raise CheckpointError(f"{path}: header lacks length/crc32")
    body = raw[unpacker.tell():]
    if len(body) != length:
        raise CheckpointError(f"{path}: body is {len(body)} bytes, header says {length} "
                              f"({'truncated' if len(body) < length else 'trailing data'})")
    if zlib.crc32(body) != crc:
        raise CheckpointError(f"{path}: CRC mismatch (corrupted)")
    try:
        content = msgpack.unpackb(zlib.decompress(body), raw=False, strict_map_key=False)
    except Exception as e:
        raise CheckpointError(f"{path}: body does not decode: {e}") from None
    if not isinstance(content, dict) or not isinstance(content.get("state"), dict):
        raise CheckpointError(f"{path}: field 'state': expected a map")
    meta = content.get("meta")
    if not isinstance(meta, dict):
        raise CheckpointError(f"{path}: field 'meta': expected a map")
    return content["state"], meta
