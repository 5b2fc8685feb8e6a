"""The supervisor behind ``dacs up``: hosts the Zenoh router, starts every
service of a deployment as its own process, restarts them per policy, shows
progress, and stops everything in order.

Start order: for each robot its levels bottom first, then the world (which
waits for all of them before tick 0). Stop order: the world first (the clock
stops), then the levels top-down, each with SIGTERM (they write their final
checkpoint), SIGKILL for anything still there after the grace period. When
the deployment's job (the world, by default) exits, the supervisor stops the
rest and exits with the job's status.
"""
from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import msgpack
import zenoh

from dacs_bus import keys
from dacs_bus.codec import CodecError, Telemetry, decode, encoding_of
from dacs_bus.config import BusConfig, router_config
from dacs_bus.lockstep import phase_at

from deploy.run.deployment import Deployment, RestartPolicy

log = logging.getLogger("dacs.supervisor")
STOP_GRACE_S = 3.5  # after the world's 1 s: everything is down within 5 s
SUPERVISOR = "supervisor"  # its status queryable: keys.health(SUPERVISOR)


@dataclass
class ServicePlan:
    name: str
    kind: str  # "world" | "level"
    robot: str
    level: str
    spec: dict
    restart: RestartPolicy
    alive_key: str


def plan_services(dep: Deployment, out_dir: Path, port: int, log_level: str = "INFO",
                  record: Path | None = None) -> list[ServicePlan]:
    """The processes of a deployment, in start order (with ``record``, a recorder first)."""
    bus = BusConfig(mode=dep.bus_mode, connect=[f"tcp/127.0.0.1:{port}"]).to_dict()
    plans: list[ServicePlan] = []
    await_alive = []
    for robot in dep.robots:
        names = [lv.name for lv in robot.levels]
        for i, lv in enumerate(robot.levels):
            init = dep.init_checkpoint(robot.name, lv.name)
            spec = {
                "robot": robot.name, "level": lv.name, "plugin": lv.plugin, "params": lv.params,
                "seed": dep.level_seed(robot.name, lv),
                "above": names[i + 1] if i + 1 < len(names) else dep.above_top(robot.name),
                "below": names[i - 1] if i > 0 else None,
                "out_dir": str(out_dir), "checkpoint_every": dep.checkpoint_every,
                "telemetry_every": dep.telemetry_every,
                "init_from": None if init is None else str(init),
                **collective_spec(dep, robot.name, lv.name),
            }
            name = f"{robot.name}.{lv.name}"
            alive = keys.alive(robot.name, lv.name)
            await_alive.append(alive)
            plans.append(ServicePlan(name, "level", robot.name, lv.name,
                                     {"kind": "level", "name": name, "bus": bus, "level": spec,
                                      "log_level": log_level},
                                     lv.restart or dep.restart, alive))
    plans += collective_plans(dep, bus, out_dir, log_level, await_alive)
    world = {
        "name": dep.world_name, "robots": [r.name for r in dep.robots],
        "controllers": {r.name: r.controller for r in dep.robots},
        "phases": [{"name": p.name, "ticks": p.ticks, "faults": p.faults} for p in dep.phases],
        "world_file": dep.world_file, "seed": dep.seed, "resend_s": dep.resend_s, "await_alive": await_alive,
        "out_dir": str(out_dir),
    }
    plans.append(ServicePlan(dep.world_name, "world", "", "world",
                             {"kind": "world", "name": dep.world_name, "bus": bus, "world": world,
                              "log_level": log_level},
                             dep.world_restart or dep.restart, keys.world_alive(dep.world_name)))
    if record is not None:
        plans.insert(0, recorder_plan(dep, plans, bus, Path(record), log_level))
    return plans


def collective_plans(dep: Deployment, bus: dict, out_dir: Path, log_level: str,
                     await_alive: list) -> list[ServicePlan]:
    """A process per ``[[collective]]`` level (``dacs_bus.collective_runtime``), started
    after the robots' levels; the world awaits its token before tick 0."""
    from dacs_bus.collective_runtime import ROBOT_CHUNK, collective_seed, service_name

    plans = []
    for c in dep.collectives:
        name, alive = service_name(c.name), keys.collective(c.name, "alive")
        spec = {"name": c.name, "plugin": c.plugin, "robots": list(c.robots), "below": c.below,
                "levels": {r.name: [lv.name for lv in r.levels] for r in dep.robots if r.name in c.robots},
                "params": c.params, "seed": collective_seed(dep.seed, c.name), "out_dir": str(out_dir),
                "checkpoint_every": dep.checkpoint_every, "telemetry_every": dep.telemetry_every}
        await_alive.append(alive)
        plans.append(ServicePlan(name, "collective", ROBOT_CHUNK, c.name,
                                 {"kind": "collective", "name": name, "bus": bus, "collective": spec,
                                  "log_level": log_level}, dep.restart, alive))
    return plans


def recorder_plan(dep: Deployment, plans: list[ServicePlan], bus: dict, path: Path, log_level: str) -> ServicePlan:
    """``dacs up --record``: a recorder started first and stopped last, whose token the
    world awaits before tick 0, so the file holds the run from its start; it records the
    deployment and every level's spec (``deploy.tools.recording``). Never restarted: a second
    one would start the file anew."""
    from deploy.tools.recording import RecorderSpec, deployment_metadata, recorder_alive

    world = plans[-1].spec["world"]
    meta, attach = deployment_metadata(dep, [p.spec["level"] for p in plans if p.kind == "level"], world)
    name = "recorder"
    alive = recorder_alive(name)
    world["await_alive"].append(alive)
    spec = RecorderSpec(path=str(path), name=name, metadata=meta, attachments=attach)
    return ServicePlan(name, "recorder", "", "recorder",
                       {"kind": "recorder", "name": name, "bus": bus, "recorder": spec.__dict__,
                        "log_level": log_level},
                       RestartPolicy(policy="never"), alive)


def collective_spec(dep: Deployment, robot: str, level: str) -> dict:
    """A level's sharing (``[sharing]``) and first tick (``join_phase``) for its LevelSpec;
    {} for a level that neither shares nor joins late (its spec as before)."""
    out = {}
    plan = dep.share_plan(robot, level)
    if plan is not None:
        out.update(share_every=plan[0], share_peers=plan[1])
    if dep.start_tick(robot):
        out["start_tick"] = dep.start_tick(robot)
    return out


@dataclass
class Running:
    plan: ServicePlan
    proc: subprocess.Popen | None = None
    restarts: int = 0
    next_start: float = 0.0
    exit_codes: list = field(default_factory=list)


class Supervisor:
    host: str | None = None  # with on_host: one host's share of a multi-host deployment
    bundle: Path | None = None  # with on_host: this host's credentials folder (dacs certs)
    remote_done: int | None = None  # the status of the world's done, when the job runs on another host
    lost_watch = None  # on a host: deploy.run.hosts.LostHostWatch
    lost: tuple | None = None  # (host, seconds gone, the wall-clock time it went) once another host was lost

    def __init__(self, dep: Deployment, out_dir: Path, port: int | None = None, progress: bool = True,
                 ready_timeout_s: float = 60.0, log_level: str = "INFO", record: Path | None = None,
                 secure: bool = True, drive: bool = False):
        self.dep, self.out = dep, Path(out_dir)
        self.port = dep.port if port is None else port
        self.progress = progress
        self.ready_timeout_s = ready_timeout_s
        self.plans = plan_services(dep, self.out, self.port, log_level, record=record)
        self.running = {p.name: Running(p) for p in self.plans}
        self.alive: set[str] = set()
        self.stop_requested = threading.Event()
        self.telemetry: dict[str, tuple[int, dict]] = {}
        self._lock = threading.Lock()
        self.job_status: int | None = None
        self.failed: str | None = None
        self.secure, self.drive = secure, drive  # mutual TLS and the run's ACL (deploy/security/__init__.py)
        self.creds = None

    # --- processes --------------------------------------------------------
    def _spawn(self, r: Running) -> None:
        logs = self.out / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        f = open(logs / f"{r.plan.name}.log", "ab")
        f.write(f"--- start {time.strftime('%H:%M:%S')} (restart {r.restarts})\n".encode())
        f.flush()
        r.proc = subprocess.Popen([sys.executable, "-m", "deploy.run.launch", json.dumps(r.plan.spec)],
                                  stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                  start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        f.close()
        log.info("started %s (pid %d)", r.plan.name, r.proc.pid)

    def _wait_alive(self, r: Running) -> bool:
        deadline = time.monotonic() + self.ready_timeout_s
        while time.monotonic() < deadline and not self.stop_requested.is_set():
            if r.plan.alive_key in self.alive:
                return True
            if r.proc.poll() is not None:
                return False
            time.sleep(0.02)
        return False

    def _on_alive(self, sample: zenoh.Sample) -> None:
        k = str(sample.key_expr)
        with self._lock:
            (self.alive.add if sample.kind == zenoh.SampleKind.PUT else self.alive.discard)(k)

    def _on_telemetry(self, sample: zenoh.Sample) -> None:
        try:
            msg = decode(sample.payload.to_bytes(), Telemetry)
        except CodecError:
            return
        with self._lock:
            self.telemetry[str(sample.key_expr)] = (msg.tick, msg.data)

    def _should_restart(self, r: Running, code: int) -> bool:
        pol = r.plan.restart
        if pol.policy == "never" or (pol.policy == "on-failure" and code == 0):
            return False
        return r.restarts < pol.max_restarts

    def _check_children(self) -> bool:
        """Handle exits; return False when the deployment is over."""
        now = time.monotonic()
        for r in self.running.values():
            if r.proc is None:
                if r.next_start and now >= r.next_start:
                    r.next_start = 0.0
                    self._spawn(r)
                continue
            code = r.proc.poll()
            if code is None:
                continue
            r.exit_codes.append(code)
            r.proc = None
            if r.plan.name == self.dep.job:
                self.job_status = code
                log.info("job %s exited with %d", r.plan.name, code)
                return False
            if self._should_restart(r, code):
                delay = r.plan.restart.backoff_s * (2 ** r.restarts)
                r.restarts += 1
                r.next_start = now + delay
                log.warning("%s exited with %d; restart %d/%d in %.1fs", r.plan.name, code, r.restarts,
                            r.plan.restart.max_restarts, delay)
            elif code != 0:
                self.failed = f"{r.plan.name} exited with {code} (restart policy {r.plan.restart.policy}, " \
                              f"{r.restarts} restarts used)"
                log.error("%s; stopping the deployment", self.failed)
                return False
        return True

    def stop_all(self) -> None:
        """World first, then levels top-down; SIGTERM, then SIGKILL after the grace."""
        world = [self.running[n] for n in (self.dep.world_name,) if n in self.running]  # not on every host
        order = world + [self.running[p.name] for p in reversed(self.plans) if p.kind != "world"]
        for r in order:
            r.next_start = 0.0
            if r.proc is not None and r.proc.poll() is None:
                r.proc.send_signal(signal.SIGTERM)
                if world and r is world[0]:  # let the clock stop before the levels go
                    _wait(r.proc, 1.0)
        deadline = time.monotonic() + STOP_GRACE_S
        for r in order:
            if r.proc is not None and not _wait(r.proc, max(0.0, deadline - time.monotonic())):
                log.warning("%s did not stop in time; killing", r.plan.name)
                r.proc.kill()
                r.proc.wait()

    # --- several hosts (deploy/run/hosts.py) -----------------------------------
    def on_host(self, host: str, certs: Path) -> "Supervisor":
        """Run only ``host``'s services of a multi-host deployment, beside a router that
        links to the other hosts' over mutual TLS; ``certs``: the folder of ``dacs certs``,
        whose ``<host>/`` subfolder must hold this host's credentials for these services
        (ValueError naming the file if not)."""
        from deploy.run.hosts import LostHostWatch, check_bundle, host_members, local_plans, watched_hosts

        self.host = host
        self.plans = local_plans(self.dep, self.plans, host)
        self.bundle = check_bundle(self.dep, host, Path(certs), host_members(self.dep, self.plans, host, self.drive))
        self.lost_watch = LostHostWatch(watched_hosts(self.dep, host), self.dep.lost_after_s)
        self.running = {p.name: Running(p) for p in self.plans}
        return self

    def _router_zenoh_config(self) -> zenoh.Config:
        if self.host is not None:
            from deploy.run.hosts import host_router_config
            from deploy.security import router_bus

            return host_router_config(self.dep, self.host, router_bus(router_config(self.port), self.creds))
        return (router_config(self.port, extra_listen=self.dep.bus_listen).to_zenoh()
                if not self.dep.bus_connect and self.creds is None else _router_with_connect(self))

    def _watch_remote_job(self, session: zenoh.Session) -> list:
        """On a host without the job (the world elsewhere): the run ends with the world's done."""
        if self.dep.job in self.running:
            return []

        def on_done(sample: zenoh.Sample) -> None:
            from dacs_bus.codec import Done

            try:
                self.remote_done = decode(sample.payload.to_bytes(), Done).status
            except CodecError as e:
                log.warning("rejected message on %s: %s", sample.key_expr, e)

        return [session.declare_subscriber(keys.world_done(self.dep.world_name), on_done)]

    def _host_lost(self) -> bool:
        """Another host this one cannot go on without has been gone past ``[hosts]
        lost_after_s``: note which and since when (the run then stops, its checkpoints written)."""
        if self.lost_watch is None:
            return False
        with self._lock:
            alive = set(self.alive)
        now = time.monotonic()
        lost = self.lost_watch.update(alive, now)
        if lost is None:
            return False
        host, since = lost
        self.lost = (host, now - since, time.strftime("%H:%M:%S", time.localtime(time.time() - (now - since))))
        log.error("host %s lost: its services' tokens gone since %s (%.0f s; [hosts] lost_after_s = %g)",
                  host, self.lost[2], self.lost[1], self.dep.lost_after_s)
        return True

    def _remote_job_done(self) -> bool:
        if self.remote_done is None:
            return False
        self.job_status = self.remote_done
        log.info("the world (on another host) is done with status %d", self.remote_done)
        return True

    # --- security (deploy/security/__init__.py) --------------------------------------
    def _secure(self) -> None:
        """Make this run's credentials and ACL in ``<out>/security`` and hand each service
        its own; register the tool credential for tools on this port."""
        if (not self.secure and self.host is None) or self.creds is not None:  # several hosts: always
            return
        from deploy.security import SECURITY_DIR, external_controllers, register_run, secure_plans

        folder = self.out / SECURITY_DIR
        if self.host is None:
            self.creds = secure_plans(self.dep, self.plans, folder, drive=self.drive)
        else:  # this host's credentials, signed by dacs certs and checked by on_host
            import shutil

            from deploy.security import give_credentials, load_run_credentials

            shutil.copytree(self.bundle, folder, dirs_exist_ok=True)
            os.chmod(folder, 0o700)
            self.creds = load_run_credentials(folder)
            give_credentials(self.plans, self.creds)
        register_run(self.port, self.creds, self.out, external_controllers(self.dep))

    # --- main -------------------------------------------------------------
    def run(self) -> int:
        def _stop(signum, _frame):
            self.stop_requested.set()

        old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
        self._secure()
        router = zenoh.open(self._router_zenoh_config())
        decls = [router.liveliness().declare_subscriber(keys.ALL_ALIVE, self._on_alive, history=True),
                 router.declare_subscriber("dacs/*/*/telemetry", self._on_telemetry),
                 self._declare_status(router)]
        decls += self._watch_remote_job(router)
        t0 = time.monotonic()
        try:
            for p in self.plans:
                r = self.running[p.name]
                self._spawn(r)
                if not self._wait_alive(r):
                    if self.stop_requested.is_set():
                        break
                    self.failed = f"{p.name} did not become alive (see {self.out / 'logs' / (p.name + '.log')})" \
                                  + _last_error(self.out / 'logs' / (p.name + '.log'))
                    log.error(self.failed)
                    break
            else:
                _say(f"dacs: {len(self.plans)} services alive on {'tls' if self.creds else 'tcp'}/127.0.0.1:{self.port} "
                     f"(logs in {self.out / 'logs'}); ready")
                last = 0.0
                while not self.stop_requested.is_set() and self._check_children() and not self._remote_job_done() \
                        and not self._host_lost():
                    time.sleep(0.05)
                    if self.progress and time.monotonic() - last >= 1.0:
                        last = time.monotonic()
                        self._print_progress(time.monotonic() - t0)
        finally:
            self.stop_all()
            for d in decls:
                d.undeclare()
            router.close()
            if self.creds is not None:
                from deploy.security import unregister_run

                unregister_run(self.port)
            for s, h in old.items():
                signal.signal(s, h)
            if self.progress:
                _say("")
        self.wall_s = time.monotonic() - t0
        if self.lost is not None:
            from deploy.run.hosts import EXIT_HOST_LOST

            host, gone_s, since = self.lost
            _say(f"dacs: host {host} lost: its services' tokens gone since {since} ({gone_s:.0f} s; [hosts] "
                 f"lost_after_s = {self.dep.lost_after_s:g}); this host's services stopped, their checkpoints in "
                 f"{self.out / 'checkpoints'}; resume every host with --init {self.out}")
            return EXIT_HOST_LOST
        if self.failed:
            return 1
        if self.job_status is None:  # interrupted
            return 130 if self.stop_requested.is_set() else 1
        return self.job_status

    # --- status queryable (dacs top) ----------------------------------------
    def _declare_status(self, session: zenoh.Session):
        """Answer ``dacs/_svc/supervisor/health`` with :meth:`status`: what only the
        supervisor knows (restarts, exit codes, the phases), for ``dacs top``."""
        key = keys.health(SUPERVISOR)
        enc, enc_err = zenoh.Encoding(encoding_of("health")), zenoh.Encoding(encoding_of("error"))

        def answer(query: zenoh.Query) -> None:
            try:
                query.reply(key, msgpack.packb(self.status(), use_bin_type=True), encoding=enc)
            except Exception as e:  # never raise into Zenoh's thread; never zero replies
                log.warning("status query failed: %s: %s", type(e).__name__, e)
                query.reply_err(msgpack.packb({"error": f"{type(e).__name__}: {e}"}), encoding=enc_err)

        return session.declare_queryable(key, answer)

    def status(self) -> dict:
        """The deployment and each service's process state and restarts (any thread)."""
        with self._lock:
            alive = set(self.alive)
        services = []
        for p in self.plans:
            r = self.running[p.name]
            proc = r.proc  # its returncode only: polling (reaping) is the main thread's
            if proc is not None and proc.returncode is None:
                state = "running" if p.alive_key in alive else "starting"
            elif r.next_start:
                state = "restarting"
            else:
                state = "exited" if r.exit_codes else "pending"
            services.append({"name": p.name, "kind": p.kind, "robot": p.robot, "level": p.level,
                             "plugin": p.spec.get("level", {}).get("plugin", ""),
                             "pid": proc.pid if proc is not None else None, "state": state,
                             "restarts": r.restarts, "max_restarts": p.restart.max_restarts,
                             "policy": p.restart.policy, "exit_codes": list(r.exit_codes)})
        return {"name": SUPERVISOR, "pid": os.getpid(), "deployment": self.dep.name, "port": self.port,
                "out": str(self.out), "ticks": self.dep.ticks, "job": self.dep.job,
                "telemetry_every": self.dep.telemetry_every,
                "phases": [{"name": ph.name, "ticks": ph.ticks} for ph in self.dep.phases],
                "state": "stopping" if self.stop_requested.is_set() else "running", "services": services}

    def _print_progress(self, elapsed: float) -> None:
        with self._lock:
            items = sorted(self.telemetry.items())
        if not items:
            return
        tick = max(t for _, (t, _) in items)
        last_t, last_tick = getattr(self, "_rate_mark", (elapsed, tick))
        rate = (tick - last_tick) / (elapsed - last_t) if elapsed > last_t else 0.0
        self._rate_mark = (elapsed, tick)
        phase = self.dep.phases[phase_at([p.ticks for p in self.dep.phases], tick)].name
        parts = [f"{phase}", f"tick {tick + 1}/{self.dep.ticks}", f"{rate:.0f} ticks/s"]
        for key, (_, data) in items:
            prog = data.get("progress")
            if prog:
                parts.append(f"{keys.parse(key).robot}.{keys.parse(key).level}: {prog}")
        line = " | ".join(parts)
        if sys.stdout.isatty():
            sys.stdout.write("\r" + line[:200].ljust(120))
            sys.stdout.flush()
        elif elapsed - getattr(self, "_printed", -1e9) >= 10.0:
            self._printed = elapsed
            print(line, flush=True)


def _router_with_connect(sup: Supervisor) -> zenoh.Config:
    cfg = router_config(sup.port, extra_listen=sup.dep.bus_listen)
    cfg.connect = list(sup.dep.bus_connect)
    if sup.creds is not None:
        from deploy.security import router_bus

        cfg = router_bus(cfg, sup.creds)
    return cfg.to_zenoh()


def _last_error(log_file: Path) -> str:
    """': <the last ERROR line of a service's log>', or '' (why it did not start)."""
    try:
        lines = [ln for ln in log_file.read_text(errors="replace").splitlines() if " ERROR " in ln]
    except OSError:
        return ""
    return f": {lines[-1].split(' ERROR ', 1)[1]}" if lines else ""


def _wait(proc: subprocess.Popen, timeout: float) -> bool:
    try:
        proc.wait(timeout=timeout)
        return True
    except subprocess.TimeoutExpired:
        return False


def _say(msg: str) -> None:
    print(msg, flush=True)
