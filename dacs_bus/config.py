"""Zenoh configuration for dacs sessions.

Embedded default: the supervisor hosts a Zenoh *router* on
``tcp/127.0.0.1:7447``; every service is a *peer* that connects there and
listens on an ephemeral loopback port, so peers link directly to each other
(measured: ~0.2 ms round trip against ~0.45 ms routed). Multicast scouting is
off and nothing listens beyond loopback unless a deployment file says so.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import zenoh

DEFAULT_PORT = 7447
DEFAULT_ENDPOINT = f"tcp/127.0.0.1:{DEFAULT_PORT}"
ENV_CONNECT = "DACS_CONNECT"  # overrides the default endpoint for tools and tests


def default_endpoint() -> str:
    return os.environ.get(ENV_CONNECT) or DEFAULT_ENDPOINT


@dataclass
class BusConfig:
    """How one process joins the bus."""

    mode: str = "peer"  # "peer" | "client" | "router"
    connect: list[str] = field(default_factory=lambda: [default_endpoint()])
    listen: list[str] = field(default_factory=lambda: ["tcp/127.0.0.1:0"])
    lease_ms: int = 3000  # liveliness of a hung process ends after this lease

    def to_zenoh(self) -> zenoh.Config:
        c = zenoh.Config()
        c.insert_json5("mode", json.dumps(self.mode))
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        c.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        c.insert_json5("transport/link/tx/lease", str(int(self.lease_ms)))
        if self.mode == "client":
            c.insert_json5("listen/endpoints", "[]")
        return c

    def to_dict(self) -> dict:
        return {"mode": self.mode, "connect": list(self.connect), "listen": list(self.listen), "lease_ms": self.lease_ms}

    @classmethod
    def from_dict(cls, d: dict) -> "BusConfig":
        return cls(**d)


def router_config(port: int = DEFAULT_PORT, host: str = "127.0.0.1", extra_listen: list[str] | None = None) -> BusConfig:
    """The supervisor's router: listens on loopback (plus any multi-host endpoints)."""
    return BusConfig(mode="router", connect=[], listen=[f"tcp/{host}:{port}"] + list(extra_listen or []))
