"""The scheduling hint (dacs_bus/sched.py): every normal thread of the process gets the
short slice (read back from the kernel), threads of another policy are left alone, and
it can be turned off. Run in a child process: the hint is for the process's lifetime."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

CHILD = r"""
import os, threading
from dacs_bus.sched import short_slice

def slice_ns(tid):
    for line in open(f"/proc/self/task/{tid}/sched"):
        if line.startswith("se.slice"):
            return int(line.split(":")[1])

ready, stop = threading.Barrier(3), threading.Event()
tids = {}

def worker(name, batch):
    if batch:
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    tids[name] = threading.get_native_id()
    ready.wait()
    stop.wait()

for name, batch in (("normal", False), ("batch", True)):
    threading.Thread(target=worker, args=(name, batch), daemon=True).start()
ready.wait()
before = {n: slice_ns(t) for n, t in tids.items()}
n = short_slice(250)
after = {n: slice_ns(t) for n, t in tids.items()}
print(n, len(os.listdir("/proc/self/task")), slice_ns(threading.get_native_id()), before["batch"], after["normal"],
      after["batch"])
"""

SCHED = Path("/proc/self/sched")
pytestmark = pytest.mark.skipif(not SCHED.exists() or "se.slice" not in SCHED.read_text(),
                                reason="the kernel shows no EEVDF slice (before Linux 6.6)")


def child(env=None):
    r = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=60,
                       env={**os.environ, **(env or {})})
    assert r.returncode == 0, r.stderr
    return [int(x) for x in r.stdout.split()]


def test_every_normal_thread_gets_the_slice_and_others_are_left_alone():
    took, threads, main_ns, batch_before, normal_ns, batch_ns = child()
    if took == 0:
        pytest.skip("the kernel refused sched_runtime (before Linux 6.12, or no permission)")
    assert took == threads - 1  # all but the batch thread
    assert main_ns == normal_ns == 250_000
    assert batch_ns == batch_before != 250_000


def test_short_slice_can_be_turned_off():
    took, _, main_ns, _, normal_ns, _ = child({"DACS_NO_SHORT_SLICE": "1"})
    assert took == 0 and main_ns != 250_000 and normal_ns != 250_000
