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
import socket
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
    # a secured run (deploy.security.secure_bus): Zenoh config insertions (path -> JSON
    # value: the TLS files), the run's access-control list, the credential's name
    zenoh_extra: dict = field(default_factory=dict)
    acl_file: str | None = None
    identity: str | None = None
    connect_timeout_ms: int | None = None  # give up joining after this (default: a peer retries forever)

    def to_zenoh(self) -> zenoh.Config:
        c = zenoh.Config()
        c.insert_json5("mode", json.dumps(self.mode))
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        c.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        c.insert_json5("transport/link/tx/lease", str(int(self.lease_ms)))
        if self.mode == "client":
            c.insert_json5("listen/endpoints", "[]")
        if self.connect_timeout_ms is not None:
            c.insert_json5("connect/timeout_ms", str(int(self.connect_timeout_ms)))
            c.insert_json5("connect/exit_on_failure", "true")
        for path, value in self.zenoh_extra.items():
            c.insert_json5(path, json.dumps(value))
        if self.acl_file:
            with open(self.acl_file) as f:
                c.insert_json5("access_control", f.read())
        return c

    def to_dict(self) -> dict:
        return {"mode": self.mode, "connect": list(self.connect), "listen": list(self.listen), "lease_ms": self.lease_ms,
                "zenoh_extra": dict(self.zenoh_extra), "acl_file": self.acl_file, "identity": self.identity,
                "connect_timeout_ms": self.connect_timeout_ms}

    @classmethod
    def from_dict(cls, d: dict) -> "BusConfig":
        return cls(**d)


def router_config(port: int = DEFAULT_PORT, host: str = "127.0.0.1", extra_listen: list[str] | None = None) -> BusConfig:
    """The supervisor's router: listens on loopback (plus any multi-host endpoints)."""
    return BusConfig(mode="router", connect=[], listen=[f"tcp/{host}:{port}"] + list(extra_listen or []))


def join_error(bus: BusConfig, error: BaseException) -> str:
    """Why a session could not join the bus, naming what failed: nothing listens at the
    endpoint, or it refused the credential given (or its lack of one)."""
    endpoint = bus.connect[0] if bus.connect else "(no endpoint)"
    host, _, port = endpoint.split("/", 1)[-1].split("#", 1)[0].rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=1.0):
            pass
    except (OSError, ValueError):
        return f"nothing listens at {endpoint} (is the deployment up, on this port?)"
    first = str(error).split(" at /", 1)[0]
    if not bus.identity:
        return (f"{endpoint} refused a session without credentials: the run requires mutual TLS "
                f"(a tool: --credentials FILE or $DACS_CREDENTIALS; 'dacs up' writes "
                f"<run folder>/security/tool.json) ({first})")
    return (f"{endpoint} refused the TLS handshake of {bus.identity}: its certificate is not one of this "
            f"run's (another run's credential?) ({first})")
