"""Service lifecycle: session, typed subscriptions, liveliness, health, clean close.

A :class:`Service` owns one Zenoh session. Control subscriptions run their
callback directly in Zenoh's receiving thread (``Callback(indirect=False)``):
no hand-off to a helper thread, no queue, no second wake-up. Each wake-up
costs 0.1-0.5 ms on a loaded 2-core machine, and a lockstep tick crosses
three or four hops, so this is where most of the bus's time went.
:meth:`subscribe` either queues typed messages to :attr:`inbox` for the
main thread, or (``handler=``) calls a handler in the receiving thread; the
lockstep services use the latter and do a whole tick's work there, under
:attr:`lock`, keeping the main thread for timers, resends and shutdown.

A payload that fails to decode is rejected: counted per key, logged
(rate-limited), dropped; nothing ever raises into Zenoh's threads.

SIGTERM/SIGINT set :attr:`stopping`; the main loop sees it within one
``poll`` timeout and :meth:`close` undeclares everything and closes the
session, so a service never hangs at exit.
"""
from __future__ import annotations

import faulthandler
import logging
import os
import queue
import signal
import threading
import time
from collections import defaultdict
from typing import Callable

import msgpack
import zenoh

from . import keys
from .codec import CodecError, Message, decode, encode, encoding_for_key, encoding_of
from .config import BusConfig, join_error
from .sched import short_slice

log = logging.getLogger("dacs")


class RateLimitedLog:
    """At most one log line per key per ``period`` seconds (plus a count of the suppressed)."""

    def __init__(self, logger: logging.Logger, period: float = 5.0):
        self.logger, self.period = logger, period
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = defaultdict(int)
        self._lock = threading.Lock()

    def warning(self, key: str, msg: str) -> None:
        now = time.monotonic()
        with self._lock:
            if now - self._last.get(key, -1e9) < self.period:
                self._suppressed[key] += 1
                return
            n, self._suppressed[key] = self._suppressed[key], 0
            self._last[key] = now
        self.logger.warning("%s%s", msg, f" ({n} similar suppressed)" if n else "")


class Health:
    """Counters a service exposes on its ``health`` queryable (thread-safe)."""

    def __init__(self):
        self._lock = threading.Lock()
        self.messages: dict[str, int] = defaultdict(int)
        self.rejects: dict[str, int] = defaultdict(int)
        self.ticks = 0
        self.started = time.time()

    def count(self, key: str, rejected: bool = False) -> None:
        with self._lock:
            (self.rejects if rejected else self.messages)[key] += 1

    def snapshot(self) -> dict:
        with self._lock:
            return {
                "messages": dict(self.messages),
                "rejects": dict(self.rejects),
                "rejects_total": sum(self.rejects.values()),
                "ticks": self.ticks,
                "uptime_s": round(time.time() - self.started, 3),
            }


class Service:
    """Base of every dacs process on the bus."""

    def __init__(self, name: str, bus: BusConfig, robot: str = "", level: str = ""):
        self.name = keys.check_service(name)
        self.robot, self.level, self.bus = robot, level, bus
        self.health = Health()
        self.state = "starting"
        self.inbox: "queue.SimpleQueue[tuple[str, Message]]" = queue.SimpleQueue()
        self.stopping = threading.Event()
        # the lockstep state of a service whose handlers run in Zenoh's threads; never held
        # while calling close()/undeclare() (those wait for running callbacks)
        self.lock = threading.RLock()
        self.failure: BaseException | None = None  # an unexpected error in a handler: the service fails
        self._rlog = RateLimitedLog(log)
        self._declared: list = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        self.session: zenoh.Session | None = None

    # --- lifecycle -------------------------------------------------------
    def open(self) -> None:
        short_slice()  # threads started from here on inherit it
        try:
            self.session = zenoh.open(self.bus.to_zenoh())
        except Exception as e:  # a clear reason, not Zenoh's bare "unable to connect"
            raise ConnectionError(f"{self.name}: could not join the bus: {join_error(self.bus, e)}") from None
        self.queryable(keys.health(self.name), lambda _params: self.health_report())
        log.info("%s: joined the bus", self.name)

    def close(self) -> None:
        self.state = "stopped"
        for d in reversed(self._declared):
            try:
                d.undeclare()
            except Exception:  # already gone with the session
                pass
        self._declared.clear()
        self._publishers.clear()
        if self.session is not None:
            try:
                self.session.close()
            finally:
                self.session = None

    def install_signal_handlers(self) -> None:
        """SIGTERM and SIGINT ask the service to stop. The handler runs in the main thread
        between two bytecodes, possibly inside ``self.stopping.set()`` or a logging call,
        whose (non-reentrant) locks that thread then holds: taking them again in the handler
        hung a level for good (its main thread in ``Event.set`` in ``on_stop``, a second
        SIGTERM waiting on the same lock; only SIGKILL ended it). So the handler takes no
        lock: a thread of its own logs and sets the event once the main thread lets go."""
        def _request(signum: int) -> None:
            log.info("%s: signal %d, stopping", self.name, signum)
            self.stopping.set()

        def _stop(signum, _frame):
            # if stopping hangs, the log says where (the supervisor kills after its grace)
            faulthandler.dump_traceback_later(2.0, exit=False)
            threading.Thread(target=_request, args=(signum,), name="dacs-stop", daemon=True).start()

        signal.signal(signal.SIGTERM, _stop)
        signal.signal(signal.SIGINT, _stop)

    def run(self) -> int:
        """Open, run :meth:`main`, close whatever happens; return the exit status."""
        self.install_signal_handlers()
        status = 1
        try:
            self.open()
            status = int(self.main() or 0)
        except ConnectionError as e:
            log.error("%s", e)
            status = 1
        except Exception:
            log.exception("%s: failed", self.name)
            status = 1
        finally:
            try:
                self.on_stop()
            except Exception:
                log.exception("%s: on_stop failed", self.name)
            self.close()
        return status

    def main(self) -> int:  # pragma: no cover - overridden
        raise NotImplementedError

    def on_stop(self) -> None:
        """Hook: last words before the session closes (final checkpoint...)."""

    # --- declarations ----------------------------------------------------
    def subscribe(self, key: str, expect: type[Message] | None = None,
                  handler: Callable[[str, Message], None] | None = None) -> None:
        """Decode messages on ``key`` in Zenoh's receiving thread; queue them to
        :attr:`inbox`, or call ``handler(key, msg)`` right there (see :meth:`fail`
        for what a handler should do with an unexpected error)."""
        inbox_put = self.inbox.put
        count = self.health.count

        def cb(sample: zenoh.Sample) -> None:
            try:
                k = str(sample.key_expr)
                msg = decode(sample.payload.to_bytes(), expect)
            except CodecError as e:
                self.reject(str(sample.key_expr), str(e))
                return
            except Exception as e:  # never raise into Zenoh's thread
                self.reject(str(sample.key_expr), f"{type(e).__name__}: {e}")
                return
            count(k)
            if handler is None:
                inbox_put((k, msg))
                return
            try:
                handler(k, msg)
            except Exception as e:
                self.reject(k, f"handler: {type(e).__name__}: {e}")

        self._declared.append(self.session.declare_subscriber(key, zenoh.handlers.Callback(cb, indirect=False)))

    def fail(self, e: BaseException) -> None:
        """From a handler in Zenoh's thread: an unexpected error ends the service
        (the main thread raises it) instead of vanishing in a callback."""
        log.error("%s: failed in a message handler: %s: %s", self.name, type(e).__name__, e, exc_info=e)
        if self.failure is None:
            self.failure = e
        self.stopping.set()

    def check_failure(self) -> None:
        if self.failure is not None:
            raise RuntimeError(f"{self.name}: a message handler failed") from self.failure

    def reject(self, key: str, why: str) -> None:
        self.health.count(key, rejected=True)
        self._rlog.warning(key, f"{self.name}: rejected message on {key}: {why}")

    def publisher(self, key: str, control: bool = True) -> zenoh.Publisher:
        """Control traffic is reliable with BLOCK congestion control (never silently
        dropped); telemetry uses DROP so a slow monitor cannot stall the lockstep.
        Every sample names its payload: the publisher's encoding is the one of what
        the key carries (``codec.encoding_for_key``)."""
        pub = self._publishers.get(key)
        if pub is None:
            enc = encoding_for_key(key)
            pub = self.session.declare_publisher(
                key,
                encoding=None if enc is None else zenoh.Encoding(enc),
                congestion_control=zenoh.CongestionControl.BLOCK if control else zenoh.CongestionControl.DROP,
                reliability=zenoh.Reliability.RELIABLE,
                express=control,
            )
            self._publishers[key] = pub
            self._declared.append(pub)
        return pub

    def publish(self, key: str, msg: Message, control: bool = True) -> None:
        self.publisher(key, control).put(encode(msg))

    def queryable(self, key: str, answer: Callable[[dict], dict]) -> None:
        """Reply msgpack maps; a failing answer replies an error, never zero replies."""
        enc = encoding_for_key(key)
        enc = zenoh.Encoding(enc) if enc else zenoh.Encoding("application/msgpack")
        enc_err = zenoh.Encoding(encoding_of("error"))

        def cb(query: zenoh.Query) -> None:
            try:
                params = dict(query.parameters) if query.parameters is not None else {}
                query.reply(key, msgpack.packb(answer(params), use_bin_type=True), encoding=enc)
            except Exception as e:
                self.reject(key, f"query failed: {type(e).__name__}: {e}")
                try:
                    query.reply_err(msgpack.packb({"error": f"{type(e).__name__}: {e}"}), encoding=enc_err)
                except Exception:
                    pass

        self._declared.append(self.session.declare_queryable(key, cb))

    def declare_alive(self, key: str) -> None:
        """Declare the liveliness token last, once every subscription is in place."""
        self._declared.append(self.session.liveliness().declare_token(key))
        short_slice()  # and Zenoh's threads, if they were started before open()
        self.state = "running"

    def watch_alive(self, key_expr: str, on_change: Callable[[str, bool], None]) -> None:
        """Follow liveliness tokens matching ``key_expr`` (with history)."""

        def cb(sample: zenoh.Sample) -> None:
            try:
                on_change(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)
            except Exception:
                log.exception("%s: liveliness callback", self.name)

        self._declared.append(self.session.liveliness().declare_subscriber(key_expr, cb, history=True))

    def health_report(self) -> dict:
        return {"name": self.name, "robot": self.robot, "level": self.level, "pid": os.getpid(),
                "state": self.state, **self.health.snapshot()}

    # --- main-thread helpers ----------------------------------------------
    def poll(self, timeout: float) -> tuple[str, Message] | None:
        try:
            return self.inbox.get(timeout=timeout)
        except queue.Empty:
            return None


def open_session(bus: BusConfig, timeout: float = 3.0) -> zenoh.Session:
    """A tool's session (``dacs ps``, tests) on ``bus``, a *client* of the router, so it
    sees every token and queryable through the router at once (a peer would first have
    to link to every other peer); returns once the router is reached. With credentials,
    ``bus`` comes from :func:`deploy.security.client_bus`."""
    try:
        s = zenoh.open(bus.to_zenoh())
    except Exception as e:
        raise ConnectionError(join_error(bus, e)) from None
    deadline = time.monotonic() + timeout
    while not list(s.info.routers_zid()):
        if time.monotonic() > deadline:
            s.close()
            raise ConnectionError(f"no Zenoh router reachable at {', '.join(bus.connect)}")
        time.sleep(0.02)
    return s
