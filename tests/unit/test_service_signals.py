"""A stop signal never deadlocks a service (no Zenoh: the handler alone)."""
from __future__ import annotations

import signal
import threading

from dacs_bus.config import BusConfig
from dacs_bus.service import Service


def test_a_signal_arriving_inside_the_stop_events_lock_does_not_hang_the_handler():
    """SIGTERM arriving while the main thread is inside ``stopping.set()`` (it holds the
    event's lock): the handler must return at once and the event be set once the lock is
    let go. (Taking the lock in the handler hung a level until SIGKILL.)"""
    svc = Service("t0.level", BusConfig())
    saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        svc.install_signal_handlers()
        handler = signal.getsignal(signal.SIGTERM)
    finally:
        for s, h in saved.items():
            signal.signal(s, h)
    done = threading.Event()
    with svc.stopping._cond:  # as the main thread inside Event.set() when the signal comes
        t = threading.Thread(target=lambda: (handler(signal.SIGTERM, None), done.set()), daemon=True)
        t.start()
        assert done.wait(2.0), "the signal handler blocked on the stop event's lock"
        assert not svc.stopping.is_set()
    assert svc.stopping.wait(2.0)
