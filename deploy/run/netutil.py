"""Small helpers for processes on loopback."""
from __future__ import annotations

import socket
import subprocess


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop_peer(session, child: subprocess.Popen, stop_pub, *declared) -> None:
    """End a benchmark's echo peer: tell it to stop, undeclare our side, close the
    session, then wait for the child (kill it after 5 s)."""
    try:
        stop_pub.put(b"stop")
        for d in declared:
            d.undeclare()
    finally:
        session.close()
        try:
            child.wait(timeout=5)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
