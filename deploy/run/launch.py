"""Entry of every service process: ``python -m deploy.run.launch SPEC_JSON``.

The supervisor starts each service as a fresh interpreter running this module
(never a fork of a process that has opened Zenoh). The child asks the kernel
to SIGTERM it if the supervisor dies, so no service outlives its supervisor.
"""
from __future__ import annotations

import ctypes
import json
import logging
import signal
import sys

from dacs_bus.config import BusConfig


def _die_with_parent() -> None:
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def build_service(spec: dict):
    bus = BusConfig.from_dict(spec["bus"])
    if spec["kind"] == "world":
        from world.service import Phase, WorldService, WorldServiceSpec

        w = dict(spec["world"])
        w["phases"] = [Phase(**p) for p in w["phases"]]
        return WorldService(WorldServiceSpec(**w), bus)
    if spec["kind"] == "level":
        from dacs_bus.level_runtime import LevelService, LevelSpec

        return LevelService(LevelSpec(**spec["level"]), bus)
    if spec["kind"] == "recorder":
        from deploy.tools.recording import RecorderService, RecorderSpec

        return RecorderService(RecorderSpec(**spec["recorder"]), bus)
    if spec["kind"] == "collective":
        from dacs_bus.collective_runtime import CollectiveService, CollectiveSpec

        return CollectiveService(CollectiveSpec(**spec["collective"]), bus)
    raise SystemExit(f"unknown service kind {spec['kind']!r}")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    spec = json.loads(argv[0])
    _die_with_parent()
    logging.basicConfig(level=spec.get("log_level", "INFO"),
                        format=f"%(asctime)s {spec['name']} %(levelname)s %(message)s")
    if not _credential_ok(spec):
        return 2
    return build_service(spec).run()


def _credential_ok(spec: dict) -> bool:
    """A secured run's service checks its credential before joining, so a missing,
    unreadable or foreign one stops it with the file and the reason (deploy/security/__init__.py)."""
    if not spec.get("credential"):
        return True
    from deploy.security import CredentialError, check_credential, load_credential

    try:
        check_credential(load_credential(spec["credential"]))
        return True
    except CredentialError as e:
        logging.getLogger("dacs").error("%s: cannot join the bus: %s", spec["name"], e)
        return False


if __name__ == "__main__":
    sys.exit(main())
