"""Every key expression of the dacs scheme, built and parsed in one place.

Scheme (``<robot>`` and ``<level>`` are chunks of ``[A-Za-z0-9_-]``)::

    dacs/<robot>/<level>/cmd        from the level above: <level>'s next command, r_g of its last transition
    dacs/<robot>/<level>/report     <level>'s cost for the last transition (r_e above)
    dacs/<robot>/<level>/telemetry  per-tick row for monitors and recorders
    dacs/<robot>/<level>/policy     queryable: evaluations and greedy actions
    dacs/<robot>/<level>/alive      liveliness token of the service
    dacs/<robot>/<level>/share      what the level learned since the last exchange (sharing on)
    dacs/<robot>/world/act          lowest level's actuator action for a tick
    dacs/<robot>/world/sense        the robot's sensors after a tick
    dacs/<robot>/world/fault        inject / clear an actuator fault
    dacs/<robot>/world/reset        put the robot back at its start pose
    dacs/_world/<world>/alive       liveliness token of a world service
    dacs/_world/<world>/done        the world finished its run
    dacs/_svc/<service>/health      queryable: a service's health counters
    dacs/_svc/<service>/alive       liveliness token of a service of no robot (a recorder)
    dacs/_collective/<name>/alive   liveliness token of a collective level (above several robots)
    dacs/_collective/<name>/telemetry  its per-tick row

Services that belong to no robot (the world, recorders) use the reserved
robot chunk ``_world`` / ``_svc``; user robots may not start with ``_``.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

ROOT = "dacs"
WORLD_LEVEL = "world"
LEVEL_TOPICS = ("cmd", "report", "telemetry", "policy", "alive", "share")
WORLD_TOPICS = ("act", "sense", "fault", "reset")
_CHUNK = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_\-]*$")
_SERVICE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")


class KeyError_(ValueError):
    """A name or key expression that does not fit the scheme."""


def check_name(kind: str, name: str) -> str:
    """Validate a robot / level / service name; return it unchanged."""
    if not isinstance(name, str) or not _CHUNK.match(name):
        raise KeyError_(
            f"{kind} name {name!r} is not valid: expected letters, digits, '_' or '-', "
            "starting with a letter or digit"
        )
    return name


def level_key(robot: str, level: str, topic: str) -> str:
    if topic not in LEVEL_TOPICS:
        raise KeyError_(f"unknown level topic {topic!r}; expected one of {LEVEL_TOPICS}")
    return f"{ROOT}/{check_name('robot', robot)}/{check_name('level', level)}/{topic}"


def world_key(robot: str, topic: str) -> str:
    if topic not in WORLD_TOPICS:
        raise KeyError_(f"unknown world topic {topic!r}; expected one of {WORLD_TOPICS}")
    return f"{ROOT}/{check_name('robot', robot)}/{WORLD_LEVEL}/{topic}"


def cmd(robot: str, level: str) -> str:
    return level_key(robot, level, "cmd")


def report(robot: str, level: str) -> str:
    return level_key(robot, level, "report")


def telemetry(robot: str, level: str) -> str:
    return level_key(robot, level, "telemetry")


def policy(robot: str, level: str) -> str:
    return level_key(robot, level, "policy")


def alive(robot: str, level: str) -> str:
    return level_key(robot, level, "alive")


def share(robot: str, level: str) -> str:
    return level_key(robot, level, "share")


def act(robot: str) -> str:
    return world_key(robot, "act")


def sense(robot: str) -> str:
    return world_key(robot, "sense")


def fault(robot: str) -> str:
    return world_key(robot, "fault")


def reset(robot: str) -> str:
    return world_key(robot, "reset")


def world_alive(world: str) -> str:
    return f"{ROOT}/_world/{check_name('world', world)}/alive"


def world_done(world: str) -> str:
    return f"{ROOT}/_world/{check_name('world', world)}/done"


def collective(name: str, topic: str) -> str:
    """A collective level's key (``services.collective``); it commands each robot's
    drive on that robot's ``cmd`` key."""
    if topic not in COLLECTIVE_TOPICS:
        raise KeyError_(f"unknown collective topic {topic!r}; expected one of {COLLECTIVE_TOPICS}")
    return f"{ROOT}/_collective/{check_name('collective', name)}/{topic}"


COLLECTIVE_TOPICS = ("alive", "telemetry")


def check_service(name: str) -> str:
    """Service names may also hold '.', as in ``r0.locomotion``."""
    if not isinstance(name, str) or not _SERVICE.match(name):
        raise KeyError_(f"service name {name!r} is not valid: expected letters, digits, '_', '-' or '.'")
    return name


def health(service: str) -> str:
    return f"{ROOT}/_svc/{check_service(service)}/health"


def service_alive(service: str) -> str:
    """The liveliness token of a service that belongs to no robot (a recorder)."""
    return f"{ROOT}/_svc/{check_service(service)}/alive"


ALL_ALIVE = f"{ROOT}/**/alive"
ALL_DONE = f"{ROOT}/_world/*/done"
ALL_HEALTH = f"{ROOT}/_svc/*/health"


@dataclass(frozen=True)
class ParsedKey:
    robot: str  # robot name, or "_world" / "_svc"
    level: str  # level name, "world", a world name or a service name
    topic: str


def parse(key: str) -> ParsedKey:
    """Split a concrete key of the scheme into (robot, level, topic)."""
    parts = str(key).split("/")
    if len(parts) != 4 or parts[0] != ROOT:
        raise KeyError_(f"key {key!r} is not of the form {ROOT}/<robot>/<level>/<topic>")
    _, robot, level, topic = parts
    if robot in ("_world", "_svc", "_collective"):
        check_service(level)
        allowed = {"_world": ("alive", "done"), "_svc": ("health", "alive"), "_collective": COLLECTIVE_TOPICS}[robot]
        if topic not in allowed:
            raise KeyError_(f"key {key!r}: topic {topic!r} not one of {allowed}")
        return ParsedKey(robot, level, topic)
    check_name("robot", robot)
    check_name("level", level)
    allowed = WORLD_TOPICS if level == WORLD_LEVEL else LEVEL_TOPICS
    if topic not in allowed:
        raise KeyError_(f"key {key!r}: topic {topic!r} not one of {allowed}")
    return ParsedKey(robot, level, topic)
