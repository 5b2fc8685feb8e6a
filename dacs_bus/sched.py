"""A scheduling hint for the lockstep's threads: a short EEVDF time slice.

A lockstep tick is a chain of wake-ups (Zenoh's transmit and receive threads
in each process along world -> levels -> world). On a machine whose cores are
busy with other work, each wake-up waits for the scheduler to let the woken
thread run, and that wait, not our code, was most of a hop's time. Linux's
EEVDF scheduler (6.6+) lets a task ask for a shorter slice (``sched_attr``'s
``sched_runtime`` for SCHED_OTHER tasks, 6.12+): a task that asks for a short
slice gets an earlier deadline, so it runs sooner when it wakes. It gets no
larger share of the CPU (nice and weight are unchanged), it just waits less,
and the tasks it preempts run in shorter pieces.

Best effort: on another OS or an older kernel, or without the permission,
nothing changes and nothing is raised.
"""
from __future__ import annotations

import ctypes
import logging
import os
import sys

log = logging.getLogger("dacs")

SLICE_US = 100  # the kernel accepts 100 us .. 100 ms; its default is 0.7-3 ms
_SYS_SCHED_SETATTR = {"x86_64": 314, "aarch64": 274}


class _SchedAttr(ctypes.Structure):
    _fields_ = [("size", ctypes.c_uint32), ("sched_policy", ctypes.c_uint32), ("sched_flags", ctypes.c_uint64),
                ("sched_nice", ctypes.c_int32), ("sched_priority", ctypes.c_uint32),
                ("sched_runtime", ctypes.c_uint64), ("sched_deadline", ctypes.c_uint64),
                ("sched_period", ctypes.c_uint64), ("sched_util_min", ctypes.c_uint32),
                ("sched_util_max", ctypes.c_uint32)]


def short_slice(slice_us: int = SLICE_US) -> int:
    """Ask for a ``slice_us`` slice for every thread of this process (threads
    started later inherit it from their creator). Returns how many threads took it."""
    if not sys.platform.startswith("linux") or os.environ.get("DACS_NO_SHORT_SLICE"):
        return 0
    nr = _SYS_SCHED_SETATTR.get(os.uname().machine)
    if nr is None:
        return 0
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return 0
    done = 0
    for tid in tids:
        try:
            if os.sched_getscheduler(tid) != os.SCHED_OTHER:
                continue  # leave batch, idle and real-time threads alone
            nice = os.getpriority(os.PRIO_PROCESS, tid)
        except OSError:
            continue
        attr = _SchedAttr(size=ctypes.sizeof(_SchedAttr), sched_policy=0, sched_nice=nice,
                          sched_runtime=int(slice_us) * 1000)
        if libc.syscall(nr, tid, ctypes.byref(attr), 0) == 0:
            done += 1
    if done < len(tids):
        log.debug("short_slice: %d of %d threads (errno %d)", done, len(tids), ctypes.get_errno())
    return done
