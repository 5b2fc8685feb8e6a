"""The scheduling hint is best effort: it never raises, and it can be turned off."""
import threading

from dacs_bus.sched import short_slice


def test_short_slice_never_raises_and_counts_threads():
    t = threading.Thread(target=threading.Event().wait, args=(0.5,), daemon=True)
    t.start()
    n = short_slice()
    assert isinstance(n, int) and n >= 0


def test_short_slice_can_be_turned_off(monkeypatch):
    monkeypatch.setenv("DACS_NO_SHORT_SLICE", "1")
    assert short_slice() == 0
