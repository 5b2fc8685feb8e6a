"""Several hosts: where each service runs, and how the hosts' routers link.

A deployment with a ``[hosts]`` table places the world and every level on one
of its hosts (``host =`` on the world, a robot, or a level; a level's own host
wins over its robot's). ``dacs up FILE --host NAME`` on a machine starts that
host's services only, secured as on one host (mutual TLS on loopback, the
run's ACL; ``deploy/security/__init__.py``), beside a router that also links to the
other hosts' routers over mutual TLS (``tls/`` endpoints). ``dacs certs`` signs every
host's credentials once with the deployment's CA and keeps none of its key on a host
(:func:`make_bundles`); each host runs with its own folder (:func:`check_bundle`), so
the routers trust each other and no host can add a member. The lockstep is unchanged: the world waits for
every level's liveliness token, wherever it runs, and the messages cross the
routers.

Each host lists the endpoints its router listens on (``listen``: the
addresses the other hosts reach it at, which also go into its router's
certificate). Its router connects to the ``connect`` endpoints it names, by
default to the ``listen`` endpoints of every host declared before it in the
file, so the hosts' routers form a connected network without any ``connect``.

The routers' lease is longer than the 3 s of the services on loopback
(:data:`HOST_LEASE_MS`): a link between hosts that is cut for less than it
costs a pause (TCP holds and retransmits what was sent), a longer cut ends the
link, and the other host's tokens with it (``docs/multi-host.md``).

A host that loses another it depends on for ``[hosts] lost_after_s`` stops with
:data:`EXIT_HOST_LOST` (:class:`LostHostWatch`).

Mostly pure logic (parsing, placement, the routers' endpoints, the lost-host watch) and
the router's Zenoh configuration; the I/O: the hosts' credential folders
(:func:`make_bundles`, :func:`check_bundle`) and whether the listen endpoints can be
bound on this machine (:func:`check_listen`).
"""
from __future__ import annotations

import ipaddress
import json
from dataclasses import dataclass, field
from pathlib import Path

from dacs_bus import keys

HOST_LEASE_MS = 10_000  # the routers' lease: a cut link between hosts shorter than this only pauses the run
TLS = "tls/"
LOST_AFTER_S = 30.0  # [hosts] lost_after_s: a host whose services' tokens stay gone this long is lost
EXIT_HOST_LOST = 75  # dacs up --host's status when a host was lost (sysexits' EX_TEMPFAIL: resume later)
SETTINGS = ("lost_after_s",)  # keys of [hosts] that are settings, not hosts


@dataclass
class HostDecl:
    name: str
    listen: list[str] = field(default_factory=list)  # tls/ADDRESS:PORT the other hosts reach this one at
    connect: list[str] = field(default_factory=list)  # the other hosts' endpoints this router connects to


def endpoint_address(endpoint: str) -> tuple[str, int]:
    """``tls/ADDRESS:PORT`` (``tls/[v6]:PORT`` for IPv6) -> (ADDRESS, PORT); ValueError if not."""
    if not endpoint.startswith(TLS):
        raise ValueError("not a tls/ endpoint")
    rest = endpoint[len(TLS):].split("#", 1)[0].split("?", 1)[0]
    if rest.startswith("["):
        addr, sep, port = rest[1:].partition("]:")
    else:
        addr, sep, port = rest.rpartition(":")
    if not sep or not addr or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError("expected tls/ADDRESS:PORT")
    try:
        unspecified = ipaddress.ip_address(addr).is_unspecified
    except ValueError:  # a DNS name
        unspecified = False
    if unspecified:
        raise ValueError(f"{addr} is no address another host can reach (name the host's own address)")
    return addr, int(port)


def parse_hosts(r) -> tuple[dict[str, HostDecl], float]:
    """The ``[hosts]`` table (``r``: the deployment reader of it): the hosts in file order,
    and ``lost_after_s``."""
    lost_after_s = r.get("lost_after_s", (int, float), LOST_AFTER_S, expected="a number of seconds")
    if not lost_after_s > 0:
        r.fail("lost_after_s", "a number of seconds > 0", lost_after_s)
    hosts: dict[str, HostDecl] = {}
    for name in [k for k in r.t if k not in SETTINGS]:
        try:
            keys.check_name("host", name)
        except keys.KeyError_ as e:
            r.fail(name, str(e).split(": ", 1)[-1], name)
        h = r.table(name)
        listen = h.get("listen", list, [])
        connect = h.get("connect", list, None)
        for k, v in (("listen", listen), ("connect", connect or [])):
            for i, e in enumerate(v):
                try:
                    if not isinstance(e, str):
                        raise ValueError("not a string")
                    endpoint_address(e)
                except ValueError as err:
                    h.fail(f"{k}[{i}]", f"a TLS endpoint such as 'tls/10.77.0.1:7447' (links between hosts "
                                        f"are TLS; {err})", e)
        h.done()
        if connect is None:  # every host before it in the file
            connect = [e for earlier in hosts.values() for e in earlier.listen]
        if not listen and not connect:
            h.fail("listen", "at least one endpoint in listen or connect (a host without either cannot reach "
                             "the others)")
        hosts[name] = HostDecl(name, list(listen), list(connect))
    if len(hosts) < 2:
        r.fail(next(iter(hosts), "lost_after_s"), "at least two hosts (one host needs no [hosts] table)")
    _check_connected(r, hosts)
    return hosts, float(lost_after_s)


def _check_connected(r, hosts: dict[str, HostDecl]) -> None:
    """Every connect endpoint is some other host's listen endpoint, and the links join all hosts."""
    owner = {e: h.name for h in hosts.values() for e in h.listen}
    links: dict[str, set[str]] = {n: set() for n in hosts}
    for h in hosts.values():
        for i, e in enumerate(h.connect):
            other = owner.get(e)
            if other is None:
                r.fail(f"{h.name}.connect[{i}]", f"the listen endpoint of another host ({sorted(owner)})", e)
            if other == h.name:
                r.fail(f"{h.name}.connect[{i}]", "another host's endpoint, not its own", e)
            links[h.name].add(other)
            links[other].add(h.name)
    seen, todo = set(), [next(iter(hosts))]
    while todo:
        n = todo.pop()
        if n not in seen:
            seen.add(n)
            todo += links[n] - seen
    cut = sorted(set(hosts) - seen)
    if cut:
        r.fail(f"{cut[0]}.connect", f"links that join host {cut[0]!r} to the others ({sorted(seen)})")


def check_host_field(r, key: str, hosts: dict[str, HostDecl], required: bool, what: str) -> str | None:
    """A ``host`` field of the world, a robot or a level: one of the hosts, given
    where the file has ``[hosts]``, absent where it has none."""
    v = r.get(key, str, None)
    if v is None:
        if required and hosts:
            r.fail(key, f"the host {what} runs on, one of {sorted(hosts)} (the file has a [hosts] table)")
        return None
    if not hosts:
        r.fail(key, "no host field without a [hosts] table declaring the hosts", v)
    if v not in hosts:
        r.fail(key, f"one of the hosts {sorted(hosts)}", v)
    return v


def service_hosts(dep) -> dict[str, str]:
    """Service name -> host, for every service of a deployment with hosts (empty without)."""
    if not dep.hosts:
        return {}
    out = {dep.world_name: dep.world_host}
    for robot in dep.robots:
        for lv in robot.levels:
            out[f"{robot.name}.{lv.name}"] = lv.host or robot.host
    return out


def check_host(dep, host: str | None) -> None:
    """``--host NAME`` is one of the file's hosts; a file with hosts needs it."""
    if host is None:
        if dep.hosts:
            raise ValueError(f"{dep.path}: the deployment runs on hosts {sorted(dep.hosts)}; expected --host NAME "
                             f"on each machine")
        return
    if not dep.hosts:
        raise ValueError(f"--host {host}: {dep.path} has no [hosts] table (it runs on one host)")
    if host not in dep.hosts:
        raise ValueError(f"--host {host}: expected one of the hosts of {dep.path}: {sorted(dep.hosts)}")


def host_addresses(dep, host: str) -> list[str]:
    """The addresses of a host's listen endpoints (its router's certificate names them)."""
    out: list[str] = []
    for e in dep.hosts[host].listen:
        a = endpoint_address(e)[0]
        if a not in out:
            out.append(a)
    return out


def default_certs_dir(dep) -> Path:
    """Where ``dacs certs`` writes and ``dacs up --host`` reads by default: certs/<run name>."""
    return Path("certs") / dep.name


BUNDLE = "bundle.json"  # a host's credentials folder: which deployment, host and members it was signed for


def host_members(dep, plans: list, host: str, drive: bool = False) -> list:
    """The members of host ``host``'s run (``deploy.security.Grant``): its services, the
    external controllers (with the world), its router's tool; its ACL lists them alone,
    so a certificate of another host's bundle can do nothing on this one."""
    from deploy.security import grants

    external = {r.name: r.external_controller for r in dep.robots if r.external_controller} \
        if host == dep.world_host else {}
    return grants(local_plans(dep, plans, host), [r.name for r in dep.robots], external, drive=drive)


def make_bundles(dep, plans: list, folder: Path, keep_ca: bool = False) -> dict[str, Path]:
    """``dacs certs``: every host's run credentials, signed once, on this machine:
    ``folder/<host>/`` holds the CA's certificate and that host's members' certificates,
    keys and ACL (:func:`deploy.security.make_credentials`), and :data:`BUNDLE`. The CA's
    key is discarded, unless ``keep_ca`` keeps it in ``folder`` (a CA kept there before is
    used again, so hosts already running go on trusting the new bundles)."""
    import shutil
    import tempfile

    from deploy.security import make_credentials
    from deploy.security.certs import authority_files, make_authority

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    kept = authority_files(folder)
    with tempfile.TemporaryDirectory() as tmp:
        ca = make_authority(folder if keep_ca or kept.key.is_file() else Path(tmp) / "ca", dep.name)
        out = {}
        for h in dep.hosts:
            members = host_members(dep, plans, h)
            bundle = folder / h
            shutil.rmtree(bundle, ignore_errors=True)
            make_credentials(bundle, members, addresses=["127.0.0.1", "localhost", *host_addresses(dep, h)],
                             authority=ca)
            (bundle / BUNDLE).write_text(json.dumps({"deployment": dep.name, "host": h,
                                                     "members": [g.cn for g in members]}, indent=1))
            out[h] = bundle
    return out


def check_bundle(dep, host: str, folder: Path, members: list | None = None) -> Path:
    """``dacs up --host``: host ``host``'s bundle in ``folder`` (``folder/<host>/``), signed
    for this deployment, this host and (given ``members``) exactly its members; ValueError
    naming the file and what was expected."""
    b = Path(folder) / host
    m = b / BUNDLE
    where = f"the folder 'dacs certs {dep.path}' writes (certs/<run name>/<host>/), copied to this machine"
    try:
        d = json.loads(m.read_text())
    except FileNotFoundError:
        raise ValueError(f"{m}: no such file; expected host {host}'s credentials in {b}/: {where}") from None
    except ValueError as e:
        raise ValueError(f"{m}: not a credentials manifest (JSON): {e}") from None
    if d.get("host") != host:
        raise ValueError(f"{m}: the credentials of host {d.get('host')!r}, not of host {host!r}: each host runs "
                         f"with its own folder of {where}")
    if d.get("deployment") != dep.name:
        raise ValueError(f"{m}: signed for deployment {d.get('deployment')!r}, not {dep.name!r}")
    if members is not None and sorted(d.get("members", [])) != sorted(g.cn for g in members):
        raise ValueError(f"{m}: signed for the members {sorted(d.get('members', []))}; this run on host {host} has "
                         f"{sorted(g.cn for g in members)}: sign again with 'dacs certs {dep.path}' (--keep-ca keeps "
                         f"the CA of the hosts already running)")
    if (b / "ca.key").exists():
        raise ValueError(f"{b}: holds a CA key; a host's folder must not (whoever reads it could add members)")
    return b


def host_router_config(dep, host: str, base):
    """The Zenoh config of host ``host``'s router. ``base``: the router of one host,
    secured with this run's router credential and ACL (``deploy.security.router_bus``;
    mutual TLS on loopback for its own services and tools); added: the host's TLS
    endpoints, the connections to the other hosts, the routers' longer lease."""
    import dataclasses

    if not base.zenoh_extra:
        raise ValueError(f"host {host}: a router between hosts needs the run's credentials (mutual TLS)")
    h = dep.hosts[host]
    bus = dataclasses.replace(base, listen=list(base.listen) + list(h.listen),
                              connect=list(base.connect) + list(h.connect), lease_ms=HOST_LEASE_MS)
    cfg = bus.to_zenoh()
    cfg.insert_json5("transport/link/tls/verify_name_on_connect", "true")
    # a router that cannot reach another yet (started first, or cut off) keeps trying
    cfg.insert_json5("connect/timeout_ms", json.dumps({"router": -1, "peer": -1, "client": 0}))
    cfg.insert_json5("connect/exit_on_failure", json.dumps({"router": False, "peer": False, "client": True}))
    return cfg


def watched_hosts(dep, host: str) -> dict[str, set[str]]:
    """The other hosts ``host`` cannot go on without, each with the liveliness tokens of its
    services: on a host without the world, the world's host (the world's token and those
    of its levels); on the world's host, every host with levels."""
    tokens: dict[str, set[str]] = {}
    for robot in dep.robots:
        for lv in robot.levels:
            tokens.setdefault(lv.host or robot.host, set()).add(keys.alive(robot.name, lv.name))
    tokens.setdefault(dep.world_host, set()).add(keys.world_alive(dep.world_name))
    if host == dep.world_host:
        return {h: t for h, t in tokens.items() if h != host}
    return {dep.world_host: tokens[dep.world_host]}


@dataclass
class LostHostWatch:
    """When another host is lost (pure: fed the live tokens and the time). A host is lost
    once it had a token up and then none of its tokens for ``lost_after_s``: a cut shorter
    than that (or than the routers' lease, which ends the tokens) only pauses the run."""
    watched: dict[str, set[str]]
    lost_after_s: float = LOST_AFTER_S
    seen: set = field(default_factory=set)  # hosts with a token seen up
    gone_since: dict = field(default_factory=dict)  # host -> when its last token went

    def update(self, alive: set[str], now: float) -> tuple[str, float] | None:
        """``alive``: the tokens up now; ``now``: a monotonic time. The first lost host and
        since when its tokens are gone, else None."""
        for h, tokens in self.watched.items():
            if tokens & alive:
                self.seen.add(h)
                self.gone_since.pop(h, None)
            elif h in self.seen:
                since = self.gone_since.setdefault(h, now)
                if now - since >= self.lost_after_s:
                    return h, since
        return None


def local_plans(dep, plans: list, host: str) -> list:
    """The supervisor's plans (``deploy.run.supervisor.ServicePlan``) of the services on
    ``host``, in start order; a service of no robot besides the world (a recorder)
    runs with the world."""
    placed = service_hosts(dep)
    return [p for p in plans if placed.get(p.name, dep.world_host) == host]


def check_listen(dep, host: str) -> None:
    """Before ``dacs up --host``: each of the host's listen endpoints can be bound on this
    machine (an address of its own, a port nobody holds); ValueError naming the endpoint."""
    import socket

    for i, e in enumerate(dep.hosts[host].listen):
        addr, port = endpoint_address(e)
        try:
            infos = socket.getaddrinfo(addr, port, type=socket.SOCK_STREAM)
            with socket.socket(infos[0][0], socket.SOCK_STREAM) as s:
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                s.bind(infos[0][4])
        except OSError as err:
            raise ValueError(f"{dep.path}: field 'hosts.{host}.listen[{i}]': cannot listen on {e} here "
                             f"({err.strerror or err}); expected an address of this machine and a free port "
                             f"(is this machine host {host!r}?)") from None
