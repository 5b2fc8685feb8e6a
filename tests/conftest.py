"""The whole suite: no process a test started may outlive the test run.

At the start the pytest process becomes a child subreaper (Linux
``PR_SET_CHILD_SUBREAPER``), so a service whose supervisor died is re-parented
to it, not to init, and stays findable. At the end every descendant still
alive fails the run (its pid and command line are printed) and is killed, so a
leak cannot come back unnoticed. Python's own helpers (a multiprocessing
resource tracker or forkserver) end with the interpreter and are not counted.
"""
from __future__ import annotations

import ctypes
import os
import signal
import time
from pathlib import Path

PR_SET_CHILD_SUBREAPER = 36
INTERPRETER_HELPERS = ("multiprocessing.resource_tracker", "multiprocessing.forkserver")


def _set_subreaper() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)
    except OSError:  # not Linux: orphans go to init, and the check sees only the live tree
        pass


def _proc_table() -> dict[int, tuple[int, str, str]]:
    """pid -> (ppid, state, command line) of every process."""
    table = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue
        fields = stat[stat.rfind(")") + 2:].split()  # after "pid (comm) "
        table[int(d.name)] = (int(fields[1]), fields[0], cmd)
    return table


def descendants(root: int) -> dict[int, str]:
    """Live (not zombie) descendants of ``root``: pid -> command line."""
    table = _proc_table()
    children: dict[int, list[int]] = {}
    for pid, (ppid, _, _) in table.items():
        children.setdefault(ppid, []).append(pid)
    out, todo = {}, list(children.get(root, []))
    while todo:
        pid = todo.pop()
        _, state, cmd = table[pid]
        if state != "Z":
            out[pid] = cmd
        todo += children.get(pid, [])
    return out


def leftovers(root: int) -> dict[int, str]:
    """Descendants of ``root`` that are not the interpreter's own helpers."""
    return {p: c for p, c in descendants(root).items() if not any(h in c for h in INTERPRETER_HELPERS)}


def _reap() -> None:
    """Collect exited orphans re-parented to this process (a subreaper must)."""
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


def pytest_sessionstart(session) -> None:
    _set_subreaper()


def pytest_sessionfinish(session, exitstatus) -> None:
    me = os.getpid()
    deadline = time.monotonic() + 10.0  # services stopping at the last test's teardown get their grace
    left = leftovers(me)
    while left and time.monotonic() < deadline:
        time.sleep(0.2)
        _reap()
        left = leftovers(me)
    if not left:
        return
    lines = "\n".join(f"  pid {p}: {c}" for p, c in sorted(left.items()))
    print(f"\nprocesses started by the tests outlived them (killed now):\n{lines}")
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    _reap()
    session.exitstatus = 1
