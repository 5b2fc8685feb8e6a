"""The anchor foot-friction model in C (``world/_anchor.c``): one call per substep
for every robot, instead of four to seven PyBullet calls and the model in Python.

Why: the anchor model is the anchor world's hot path; written in Python it made a
tick about 1.4x as long as with Bullet's own friction (docs/performance.md). The
C model sends Bullet the same commands PyBullet's own functions send and does the
arithmetic of :class:`world.foot_friction.AnchorFriction` in the same order, so
the world's numbers are the same, bit for bit (tests/unit/test_world_anchor_c.py).

How it reaches the physics: PyBullet keeps its clients' handles in a static table
(``sPhysicsClients1`` in pybullet.c). :func:`bind` reads that table's offset from
the module's ELF symbol table, and the C side checks the handle it finds there
(it must accept commands and count the same bodies as PyBullet does). Where
anything of this fails (no compiler at install, a stripped or different PyBullet
build), :func:`bind` returns None and the world runs the Python model.
"""
from __future__ import annotations

import functools
import logging
import os
import struct
from typing import Callable

log = logging.getLogger("dacs.world")

TABLE_SYMBOL = b"sPhysicsClients1"
ENABLED = True  # tests set it False to compare with the Python model


def elf_symbol(path: str, name: bytes) -> int | None:
    """The value (offset from the load base) of symbol ``name`` in the ELF64
    little-endian shared object at ``path``'s symbol table; None if absent."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        return None
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    for sh in sections:
        if sh[1] != 2:  # SHT_SYMTAB
            continue
        offset, size, link, entsize = sh[4], sh[5], sh[6], sh[9]
        strtab = sections[link][4]
        for off in range(offset, offset + size, entsize):
            st_name, _info, _other, _shndx, st_value, _size = struct.unpack_from("<IBBHQQ", data, off)
            start = strtab + st_name
            if data[start:start + len(name) + 1] == name + b"\0":
                return st_value
    return None


@functools.lru_cache(maxsize=1)
def _table_offset() -> tuple[str, int] | None:
    import pybullet

    path = os.path.realpath(pybullet.__file__)
    try:
        off = elf_symbol(path, TABLE_SYMBOL)
    except (OSError, struct.error) as e:
        log.info("anchor model in C: cannot read %s: %s", path, e)
        return None
    if off is None:
        log.info("anchor model in C: %s has no symbol %s", path, TABLE_SYMBOL.decode())
        return None
    return path, off


def bind(client: int, mu_of: Callable[[int, int], float]):
    """A ``world._anchor.Binding`` for PyBullet client ``client`` (``mu_of(body, link)``:
    a surface's friction), or None where the C model cannot run here."""
    try:
        from . import _anchor
    except ImportError:
        return None
    import pybullet as p

    where = _table_offset()
    if where is None:
        return None
    try:
        b = _anchor.Binding(where[0], where[1], client, mu_of)
    except (RuntimeError, ValueError) as e:
        log.info("anchor model in C: %s", e)
        return None
    if b.num_bodies() != p.getNumBodies(physicsClientId=client):
        log.info("anchor model in C: the handle found does not match client %d", client)
        return None
    return b


def feet(body: int, links: list[int], k: float, d: float):
    """One robot's feet for the C model: the state of an AnchorFriction, kept in C."""
    from . import _anchor

    return _anchor.Feet(body, tuple(links), k, d)
