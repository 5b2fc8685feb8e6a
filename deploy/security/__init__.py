"""Secure by default: every link of a deployment is mutual TLS, and every session
applies one access-control list.

Why mTLS and not user/password. Services are Zenoh *peers* that link directly to
each other, so each of them listens, and each link has to be authenticated and
confined at both of its ends. Zenoh's user/password check is one-way: the
session that *opens* a link proves its name to the one that accepts it, and the
opener learns nothing about the acceptor, so a peer could not apply an access
rule by name on a link it opened. With mutual TLS both ends show a certificate
signed by the run's own authority, both learn the other's name (its certificate's
common name, the ACL's ``cert_common_names`` subject), and the link is encrypted,
which links between hosts need anyway.

Per run, :func:`make_credentials` writes into ``<run folder>/security/`` (0700; keys
0600): a certificate authority made for this run (``ca.pem``; its key is discarded
once every certificate is signed, so nobody can add a member), one certificate
per service (``services/<name>.pem``), the router's, a *tool* credential (reads
everything, drives nothing: ``dacs ps``, ``dacs echo``...), a credential for each
external controller the deployment declares, and, only on request
(``dacs up --drive``), a *drive* credential that may put on every robot's keys
(external controllers, tests). ``acl.json`` is the ``access_control`` section
every session of the run loads (:func:`acl`): default deny; a router may do
anything (it forwards only what it admitted); each service may read (subscribe,
query, watch liveliness) only what it consumes and put only its own topics
(:data:`GRANTS`, per service kind), declare only its own liveliness token and
answer only its own queryables; the tool, the drive credential and a recorder
read everything (:data:`READ_SCOPE`).

A credential file (``tool.json``, ``drive.json``, ``services/<name>.json``) names
its certificate, key and the run's CA, relative to itself. Tools find one with
``--credentials FILE``, ``$DACS_CREDENTIALS``, or else the run listening on the
endpoint's port: ``dacs up`` registers its tool credential under
:func:`runs_dir` while it runs (:func:`register_run`, :func:`find_credential`).
"""
from __future__ import annotations

import datetime
import ipaddress
import json
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

from dacs_bus import keys

ENV_CREDENTIALS = "DACS_CREDENTIALS"
SECURITY_DIR = "security"
ROUTER, TOOL, DRIVE = "router", "tool", "drive"  # the CNs of the run's non-service members
SERVICE_CN = "service:"  # + service name: a service's CN (service names never hold ':')
VALID_DAYS = 365
CONNECT_TIMEOUT_MS = 5000  # a service that cannot join in this time stops (no silent retrying)
ALL_MESSAGES = ("put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                "liveliness_token", "declare_liveliness_subscriber", "liveliness_query")
READ_MESSAGES = ("declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query")
SAMPLE_MESSAGES = ("put", "delete")  # what a subscriber receives: sent to a member only on what it reads
READ_SCOPE = f"{keys.ROOT}/**"


class CredentialError(ValueError):
    """A credential that cannot be used, named with the file and what is wrong."""


# --- what each member may do (pure) ------------------------------------------


@dataclass
class Grant:
    """What one member may do: read (subscribe, query, watch liveliness) on ``read``, put
    on ``put``, declare liveliness tokens on ``tokens``, declare queryables on (and reply
    on) ``queryables``."""

    cn: str
    read: list[str] = field(default_factory=list)
    put: list[str] = field(default_factory=list)
    tokens: list[str] = field(default_factory=list)
    queryables: list[str] = field(default_factory=list)


def service_cn(name: str) -> str:
    return SERVICE_CN + keys.check_service(name)


def _level_grant(name: str, robot: str, level: str, below: str | None, above: str | None = None,
                 peers: Iterable[str] = ()) -> Grant:
    """A level reads its robot's sense, the cmd from above (if a level is above), its
    below's report (if a level is below) and each sharing peer's share and token; it puts
    its command down (the robot's act at the bottom) and its own topics (report,
    telemetry, share...: every level topic but the cmd it receives, its queryable policy
    and its token)."""
    down = keys.act(robot) if below is None else keys.cmd(robot, below)
    own = [keys.level_key(robot, level, t) for t in keys.LEVEL_TOPICS if t not in ("cmd", "policy", "alive")]
    read = [keys.sense(robot)] + ([keys.cmd(robot, level)] if above is not None else []) \
        + ([keys.report(robot, below)] if below is not None else []) \
        + [k for p in peers for k in (keys.share(p, level), keys.alive(p, level))]
    return Grant(service_cn(name), read=read, put=[down] + own,
                 tokens=[keys.alive(robot, level)],
                 queryables=[keys.policy(robot, level), keys.health(name)])


def _grant_level(plan) -> Grant:
    s = plan.spec["level"]
    return _level_grant(plan.name, s["robot"], s["level"], s.get("below"), s.get("above"),
                        s.get("share_peers", ()) if s.get("share_every") else ())


def _grant_world(plan) -> Grant:
    """The world reads its robots' acts, faults and resets and every token (whose
    controllers are alive); it puts their senses and its done."""
    w = plan.spec["world"]
    read = [k for r in w["robots"] for k in (keys.act(r), keys.fault(r), keys.reset(r))] + [keys.ALL_ALIVE]
    return Grant(service_cn(plan.name), read=read,
                 put=[keys.sense(r) for r in w["robots"]] + [keys.world_done(w["name"])],
                 tokens=[plan.alive_key], queryables=[keys.health(plan.name)])


def _grant_reader(plan) -> Grant:
    """A service that only reads (the recorder): everything, its token and its health."""
    return Grant(service_cn(plan.name), read=[READ_SCOPE], tokens=[plan.alive_key],
                 queryables=[keys.health(plan.name)])


def _grant_collective(plan) -> Grant:
    """A level above several robots reads their senses and every token (whose levels
    are alive); it puts the cmd of each of its robots' top levels and its telemetry."""
    c = plan.spec["collective"]
    return Grant(service_cn(plan.name), read=[keys.sense(r) for r in c["robots"]] + [keys.ALL_ALIVE],
                 put=[keys.cmd(r, c["below"]) for r in c["robots"]] + [keys.collective(c["name"], "telemetry")],
                 tokens=[plan.alive_key], queryables=[keys.health(plan.name)])


# service kind -> its grant, from its plan (deploy.run.supervisor.ServicePlan: name, kind,
# spec, alive_key). A new kind of service adds its entry here; a kind without one
# gets the reader's grant (its own token and health, no puts).
GRANTS: dict[str, Callable] = {"level": _grant_level, "world": _grant_world, "recorder": _grant_reader,
                               "collective": _grant_collective}


def grants(plans: Iterable, robots: Iterable[str], external: dict[str, str] | None = None,
           drive: bool = False) -> list[Grant]:
    """Every member's grant: each planned service's, each external controller's
    (``external``: robot -> its controller's level name, as a bottom level), the drive
    credential's (every robot's keys) when asked, and the tool's (reads only)."""
    out = [GRANTS.get(p.kind, _grant_reader)(p) for p in plans]
    for robot, level in sorted((external or {}).items()):  # a bottom level that may also reset its robot
        g = _level_grant(f"{robot}.{level}", robot, level, None)
        g.read.append(keys.ALL_DONE)
        g.put.append(keys.reset(robot))
        out.append(g)
    if drive:
        scope = [f"{keys.ROOT}/{keys.check_name('robot', r)}/**" for r in robots]
        out.append(Grant(DRIVE, read=[READ_SCOPE], put=scope, tokens=scope, queryables=scope))
    out.append(Grant(TOOL, read=[READ_SCOPE]))
    return out


def grants_table(members: list[Grant]) -> str:
    """The members' grants as a Markdown table (docs/security.md shows one deployment's)."""
    cell = lambda ks: "<br>".join(f"`{k}`" for k in ks) or "nothing"  # noqa: E731
    rows = ["| member | reads | puts | declares |", "|---|---|---|---|"]
    rows += [f"| `{g.cn}` | {cell(g.read)} | {cell(g.put)} | {cell(g.tokens + g.queryables)} |" for g in members]
    return "\n".join(rows)


def acl(members: list[Grant], routers: Iterable[str] = (ROUTER,)) -> dict:
    """The ``access_control`` section of every session of a run: default deny; the
    ``routers`` (CNs) may do anything; each member may read (declare subscribers, query,
    watch liveliness), put, declare tokens and queryables only where its :class:`Grant`
    says, and samples are sent to it only on what it reads (egress: a publisher's own
    session holds the line too, whatever a link learned first); declarations, queries
    and replies are sent to every member (they tell it where its own puts go)."""
    routers = list(routers)
    everyone = routers + [g.cn for g in members]
    if len(set(everyone)) != len(everyone):
        raise ValueError(f"member names are not distinct: {everyone}")
    rules = [{"id": "learn", "permission": "allow", "flows": ["egress"], "key_exprs": ["**"],
              "messages": [m for m in ALL_MESSAGES if m not in SAMPLE_MESSAGES]},
             {"id": "route", "permission": "allow", "flows": ["ingress", "egress"], "messages": list(ALL_MESSAGES),
              "key_exprs": ["**"]}]
    subjects = [{"id": cn, "cert_common_names": [cn]} for cn in everyone]
    policies = [{"id": "members", "rules": ["learn"], "subjects": everyone},
                {"id": "routers", "rules": ["route"], "subjects": routers}]
    for i, g in enumerate(members):
        own = []
        for what, flow, messages, key_exprs in (
                ("read", "ingress", READ_MESSAGES, g.read), ("receive", "egress", SAMPLE_MESSAGES, g.read),
                ("put", "ingress", ["put"], g.put), ("token", "ingress", ["liveliness_token"], g.tokens),
                ("answer", "ingress", ["declare_queryable", "reply"], g.queryables)):
            if key_exprs:
                rid = f"{i}:{what}"
                rules.append({"id": rid, "permission": "allow", "flows": [flow], "messages": list(messages),
                              "key_exprs": list(key_exprs)})
                own.append(rid)
        if own:
            policies.append({"id": f"{i}:{g.cn}", "rules": own, "subjects": [g.cn]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


# --- credentials on disk -------------------------------------------------------


@dataclass(frozen=True)
class Credential:
    """One member's files: its certificate and key, and the run's CA."""

    name: str  # the certificate's common name
    ca: Path
    cert: Path
    key: Path
    file: Path | None = None  # the credential file it was read from

    def to_file(self, path: Path) -> None:
        base = path.parent.resolve()
        rel = lambda p: os.path.relpath(Path(p).resolve(), base)  # noqa: E731
        _write(path, json.dumps({"name": self.name, "ca": rel(self.ca), "cert": rel(self.cert),
                                 "key": rel(self.key)}, indent=1).encode(), private=True)


def load_credential(path: str | Path) -> Credential:
    """A credential file; :class:`CredentialError` naming the file and the field if not."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise CredentialError(f"{path}: no such credential file") from None
    except (OSError, ValueError) as e:
        raise CredentialError(f"{path}: not a readable credential file (JSON): {e}") from None
    for k in ("name", "ca", "cert", "key"):
        if not isinstance(d.get(k), str):
            raise CredentialError(f"{path}: field {k!r}: expected a string, got {d.get(k)!r}")
    base = path.parent
    return Credential(d["name"], base / d["ca"], base / d["cert"], base / d["key"], path)


def check_credential(cred: Credential) -> None:
    """Before joining: the files exist and are readable, the certificate is signed by the
    CA and valid now; :class:`CredentialError` names what failed."""
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    where = f" (credential {cred.file})" if cred.file else ""
    for what, p in (("CA certificate", cred.ca), ("certificate", cred.cert), ("private key", cred.key)):
        if not Path(p).is_file():
            raise CredentialError(f"{p}: no such file: the {what} of {cred.name!r}{where}")
        if not os.access(p, os.R_OK):
            raise CredentialError(f"{p}: not readable: the {what} of {cred.name!r}{where}")
    try:
        ca = x509.load_pem_x509_certificate(Path(cred.ca).read_bytes())
        cert = x509.load_pem_x509_certificate(Path(cred.cert).read_bytes())
    except ValueError as e:
        raise CredentialError(f"{cred.cert} or {cred.ca}: not a PEM certificate{where}: {e}") from None
    try:
        cert.verify_directly_issued_by(ca)
    except Exception:
        raise CredentialError(f"{cred.cert}: not signed by the CA {cred.ca}{where}: "
                              "a certificate of another run or deployment") from None
    now = datetime.datetime.now(datetime.timezone.utc)
    if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
        raise CredentialError(f"{cred.cert}: not valid now (valid {cert.not_valid_before_utc:%Y-%m-%d} to "
                              f"{cert.not_valid_after_utc:%Y-%m-%d}){where}")
    cns = [a.value for a in cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)]
    if cns != [cred.name]:
        raise CredentialError(f"{cred.cert}: its common name is {cns}, the credential says {cred.name!r}{where}")


def _write(path: Path, data: bytes, private: bool) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if private else 0o644)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    os.chmod(path, 0o600 if private else 0o644)


def _private_dir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    os.chmod(path, 0o700)
    return path


@dataclass
class RunCredentials:
    """The files :func:`make_credentials` wrote for one run."""

    folder: Path
    acl_file: Path
    router: Credential
    tool: Path  # credential files
    drive: Path | None
    services: dict[str, Path]  # service (or external controller) name -> its credential file

    def service(self, name: str) -> Path:
        return self.services[name]


def make_credentials(folder: Path, members: list[Grant], routers: Iterable[str] = (ROUTER,),
                     addresses: Iterable[str] = ("127.0.0.1", "localhost"), authority=None) -> RunCredentials:
    """A CA for this run, a certificate for every member and router, the ACL; the CA's key
    is not kept. ``addresses``: the subject alternative names of every certificate.
    ``authority``: sign with this CA instead (a ``deploy.security.certs.Authority``: the deployment's,
    which its hosts share), whose key stays where it is."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    folder = _private_dir(Path(folder))
    svc_dir = _private_dir(folder / "services")
    now = datetime.datetime.now(datetime.timezone.utc) - datetime.timedelta(minutes=5)
    until = now + datetime.timedelta(days=VALID_DAYS)
    pem = serialization.Encoding.PEM
    name = lambda cn: x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])  # noqa: E731
    if authority is not None:  # several hosts (deploy/run/hosts.py): every host's run chains to one CA
        ca = x509.load_pem_x509_certificate(Path(authority.cert).read_bytes())
        ca_key = serialization.load_pem_private_key(Path(authority.key).read_bytes(), None)
        ca_name = ca.subject
    else:
        ca_key = ec.generate_private_key(ec.SECP256R1())
        ca_name = name(f"dacs run CA {os.urandom(4).hex()}")
        ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
              .serial_number(x509.random_serial_number()).not_valid_before(now).not_valid_after(until)
              .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
              .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                           content_commitment=False, key_encipherment=False, data_encipherment=False,
                                           key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
              .sign(ca_key, hashes.SHA256()))
    ca_file = folder / "ca.pem"
    _write(ca_file, ca.public_bytes(pem), private=False)
    sans = []
    for a in addresses:
        try:
            sans.append(x509.IPAddress(ipaddress.ip_address(a)))
        except ValueError:
            sans.append(x509.DNSName(a))

    def issue(cn: str, stem: Path) -> Credential:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (x509.CertificateBuilder().subject_name(name(cn)).issuer_name(ca_name).public_key(key.public_key())
                .serial_number(x509.random_serial_number()).not_valid_before(now).not_valid_after(until)
                .add_extension(x509.SubjectAlternativeName(sans), critical=False)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                      ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
                .sign(ca_key, hashes.SHA256()))
        file = lambda ext: stem.parent / (stem.name + ext)  # noqa: E731 (names hold dots)
        c = Credential(cn, ca_file, file(".pem"), file(".key"))
        _write(c.cert, cert.public_bytes(pem), private=False)
        _write(c.key, key.private_bytes(pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()),
               private=True)
        c.to_file(file(".json"))
        return Credential(cn, c.ca, c.cert, c.key, file(".json"))

    routers = list(routers)
    router = issue(routers[0], folder / ROUTER)
    services, tool, drive = {}, None, None
    for g in members:
        if g.cn == TOOL:
            tool = issue(TOOL, folder / TOOL).file
        elif g.cn == DRIVE:
            drive = issue(DRIVE, folder / DRIVE).file
        elif g.cn.startswith(SERVICE_CN):
            svc = g.cn[len(SERVICE_CN):]
            services[svc] = issue(g.cn, svc_dir / svc).file
        else:
            raise ValueError(f"unknown member {g.cn!r}")
    acl_file = folder / "acl.json"
    _write(acl_file, json.dumps(acl(members, routers), indent=1).encode(), private=False)
    return RunCredentials(folder, acl_file, router, tool, drive, services)


# --- Zenoh configuration --------------------------------------------------------


def to_tls(endpoint: str) -> str:
    """``tcp/HOST:PORT`` -> ``tls/HOST:PORT`` (a secured run listens on TLS only)."""
    return "tls/" + endpoint[4:] if endpoint.startswith("tcp/") else endpoint


def zenoh_fragment(cred: Credential) -> dict:
    """Zenoh config insertions (path -> JSON value) for a session with ``cred``: TLS links
    only, mutual, against the run's CA (the ACL is :attr:`BusConfig.acl_file`)."""
    frag = {
        "transport/link/protocols": ["tls"],
        "transport/link/tls": {
            "root_ca_certificate": str(cred.ca), "enable_mtls": True,
            "listen_certificate": str(cred.cert), "listen_private_key": str(cred.key),
            "connect_certificate": str(cred.cert), "connect_private_key": str(cred.key),
        },
    }
    return frag


def secure_bus(bus, cred: Credential, acl_file: Path | None):
    """A :class:`~dacs_bus.config.BusConfig` joined with ``cred``: its endpoints TLS, the
    credential's files and the ACL in its Zenoh config, a bounded connect time."""
    import dataclasses

    return dataclasses.replace(
        bus, connect=[to_tls(e) for e in bus.connect], listen=[to_tls(e) for e in bus.listen],
        zenoh_extra=zenoh_fragment(cred), acl_file=None if acl_file is None else str(acl_file),
        identity=f"{cred.name!r} (credential {cred.file})" if cred.file else repr(cred.name),
        connect_timeout_ms=CONNECT_TIMEOUT_MS)


# --- finding a run's tool credential ------------------------------------------


def runs_dir() -> Path:
    """Where running supervisors note their credentials, by port: private to this user."""
    base = os.environ.get("XDG_RUNTIME_DIR")
    d = Path(base) / "dacs" if base and Path(base).is_dir() else Path(f"/tmp/dacs-{os.getuid()}")
    d.mkdir(mode=0o700, parents=True, exist_ok=True)
    st = d.stat()
    if st.st_uid != os.getuid() or stat.S_IMODE(st.st_mode) & 0o077:
        raise CredentialError(f"{d}: not a private folder of this user (owner uid {st.st_uid}, "
                              f"mode {stat.S_IMODE(st.st_mode):o}); remove it")
    return d


def register_run(port: int, creds: RunCredentials, out: Path, controllers: Iterable[str] = ()) -> Path:
    """Note this process's run on ``port``: its tool, drive and external controllers'
    (``controllers``: their names, ``<robot>.<level>``) credential files."""
    for stale in runs_dir().glob("*.json"):  # of supervisors that were killed
        if stale.stem.isdigit() and registered_run(int(stale.stem)) is None:
            stale.unlink(missing_ok=True)
    entry = runs_dir() / f"{port}.json"
    _write(entry, json.dumps({"pid": os.getpid(), "out": str(out), "tool": str(creds.tool),
                              "drive": None if creds.drive is None else str(creds.drive),
                              "controllers": {c: str(creds.services[c]) for c in controllers}}).encode(),
           private=True)
    return entry


def unregister_run(port: int) -> None:
    try:
        entry = runs_dir() / f"{port}.json"
        if json.loads(entry.read_text()).get("pid") == os.getpid():
            entry.unlink()
    except (OSError, ValueError, CredentialError):
        pass


def endpoint_port(endpoint: str) -> int | None:
    try:
        return int(endpoint.split("#", 1)[0].rsplit(":", 1)[1])
    except (IndexError, ValueError):
        return None


def registered_run(port: int) -> dict | None:
    """The run of this user's that listens on ``port`` (None if none runs there)."""
    try:
        entry = json.loads((runs_dir() / f"{port}.json").read_text())
        os.kill(int(entry["pid"]), 0)
        return entry
    except (OSError, ValueError, KeyError, TypeError, CredentialError):
        return None


def find_credential(endpoint: str, explicit: str | Path | None = None, role: str = TOOL) -> Path | None:
    """A tool's credential file: ``explicit``, else ``$DACS_CREDENTIALS``, else the
    ``role`` credential of this user's run on the endpoint's port: ``tool``, ``drive``
    (when the run made one) or an external controller's (``<robot>.<level>``)."""
    if explicit:
        return Path(explicit)
    if os.environ.get(ENV_CREDENTIALS):
        return Path(os.environ[ENV_CREDENTIALS])
    port = endpoint_port(endpoint)
    run = registered_run(port) if port is not None else None
    path = (run.get(role) if role in (TOOL, DRIVE) else run.get("controllers", {}).get(role)) if run else None
    return Path(path) if path else None


# --- a run's services -----------------------------------------------------------


def load_run_credentials(folder: Path) -> RunCredentials:
    """The credentials :func:`make_credentials` wrote in ``folder`` (a host's bundle of
    ``dacs certs``, copied into its run)."""
    folder = Path(folder)
    drive = folder / f"{DRIVE}.json"
    return RunCredentials(folder, folder / "acl.json", load_credential(folder / f"{ROUTER}.json"),
                          folder / f"{TOOL}.json", drive if drive.is_file() else None,
                          {p.stem: p for p in sorted((folder / "services").glob("*.json"))})


def secure_plans(dep, plans: list, folder: Path, drive: bool = False) -> RunCredentials:
    """``dacs up`` on one host: make the run's credentials in ``folder`` and give each
    planned service its own (:func:`give_credentials`)."""
    external = {r.name: r.external_controller for r in dep.robots if r.external_controller}
    members = grants(plans, [r.name for r in dep.robots], external, drive=drive)
    creds = make_credentials(folder, members)
    give_credentials(plans, creds)
    return creds


def give_credentials(plans: list, creds: RunCredentials) -> None:
    """Each planned service its credential: its spec's ``bus`` secured, ``credential`` its
    file (checked at launch)."""
    from dacs_bus.config import BusConfig

    for p in plans:
        file = creds.service(p.name)
        bus = secure_bus(BusConfig.from_dict(p.spec["bus"]), load_credential(file), creds.acl_file)
        p.spec["bus"] = bus.to_dict()
        p.spec["credential"] = str(file)


def external_controllers(dep) -> list[str]:
    """The names (``<robot>.<level>``) of the deployment's external controllers."""
    return [f"{r.name}.{r.external_controller}" for r in dep.robots if r.external_controller]


def router_bus(router, creds: RunCredentials):
    """The supervisor's router (a :class:`~dacs_bus.config.BusConfig`) secured with the
    run's router credential and ACL; it waits for nobody (no connect time-out)."""
    import dataclasses

    return dataclasses.replace(secure_bus(router, creds.router, creds.acl_file), connect_timeout_ms=None)


def client_bus(endpoint: str, credentials: str | Path | None = None, role: str = TOOL, timeout_s: float = 3.0):
    """A tool's :class:`~dacs_bus.config.BusConfig` (a client of the router): with the
    credential :func:`find_credential` finds (checked first), else none (plain TCP)."""
    import dataclasses

    from dacs_bus.config import BusConfig

    bus = BusConfig(mode="client", connect=[endpoint])
    path = find_credential(endpoint, credentials, role)
    if path is None:
        return bus
    cred = load_credential(path)
    check_credential(cred)
    return dataclasses.replace(secure_bus(bus, cred, None), connect_timeout_ms=int(timeout_s * 1000))


def open_client(connect: str | None = None, timeout: float = 3.0, credentials=None, role: str = TOOL):
    """A tool's Zenoh session, a client of the router at ``connect`` (default: this
    machine's run), with the credential :func:`find_credential` finds: ``credentials``
    (a file), ``$DACS_CREDENTIALS``, or the ``role`` credential of this user's run on
    that port: "tool" (reads), "drive" (may drive, when the run made one) or an
    external controller's, "<robot>.<level>"."""
    from dacs_bus.config import default_endpoint
    from dacs_bus.service import open_session

    return open_session(client_bus(connect or default_endpoint(), credentials, role, timeout), timeout)
