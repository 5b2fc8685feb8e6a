"""``dacs top``: a live view of a running deployment, like htop (see ``deploy/tools/top.py``).

On a terminal it redraws in place (``rich.live.Live``) until Ctrl-C; with
``--once`` or ``--frames N``, or when stdout is not a terminal, it prints
plain frames one after the other (``--json``: one JSON line per frame).
"""
from __future__ import annotations

import json
import sys
import threading
import time
from collections import deque

from deploy.commands.tools import connect_opts

TELEMETRY = "dacs/*/*/telemetry"
PLAIN_WIDTH = 140  # columns of a plain frame at least (no table column cut short)


class BusSampler:
    """One session: telemetry queued as it comes (the callback only appends, so a
    slow view never holds Zenoh's threads), tokens and health replies fetched per sample."""

    def __init__(self, session, timeout: float = 2.0):
        self.s, self.timeout = session, timeout
        self._tel: deque = deque(maxlen=100_000)
        self._sub = session.declare_subscriber(
            TELEMETRY, lambda smp: self._tel.append((str(smp.key_expr), smp.payload.to_bytes())))

    def sample(self):
        import msgpack

        from dacs_bus import keys
        from dacs_bus.codec import CodecError, Telemetry, decode

        from deploy.run.supervisor import SUPERVISOR
        from deploy.tools.top import Sample

        alive = sorted(str(r.ok.key_expr) for r in self.s.liveliness().get(keys.ALL_ALIVE, timeout=self.timeout)
                       if r.ok)
        health, sup = {}, None
        for rep in self.s.get(keys.ALL_HEALTH, timeout=self.timeout):
            if not rep.ok:
                continue
            try:
                h = msgpack.unpackb(rep.ok.payload.to_bytes(), raw=False)
                name = h["name"]
            except Exception:
                continue  # not a dacs health reply
            if str(rep.ok.key_expr) == keys.health(SUPERVISOR):
                sup = h
            else:
                health[name] = h
        tel = []
        while self._tel:
            key, data = self._tel.popleft()
            try:
                p = keys.parse(key)
                m = decode(data, Telemetry)
            except (CodecError, keys.KeyError_):
                continue
            tel.append((p.robot, p.level, m.tick, m.data))
        return Sample(now=time.time(), alive=alive, health=health, supervisor=sup, telemetry=tel)

    def close(self) -> None:
        self._sub.undeclare()


def command_names(plugin: str):
    """The names of a plugin's commands as its trace row counts them (its
    ``commands``; at the top, its ``actions``); None if it cannot be loaded here."""
    return plugin_names(plugin)[0]


def plugin_names(plugin: str) -> tuple[tuple | None, tuple | None]:
    """(the names of a trace row's ``command``, of its ``action``) for a plugin: its
    ``commands`` (at the top: its ``actions``) and its ``actions``; None where unknown."""
    from dacs_bus.plugin import PluginError, load_plugin_class

    try:
        cls = load_plugin_class(plugin)
    except (PluginError, ImportError):
        return None, None

    def names(xs):
        xs = tuple(xs or ())
        return xs if xs and all(isinstance(n, str) for n in xs) else None

    actions = names(getattr(cls, "actions", ()))
    return names(cls.commands) or actions, actions


def cmd_top(args) -> int:
    import functools

    import zenoh
    from rich.console import Console

    from deploy.security import open_client

    from deploy.security import CredentialError
    from deploy.tools.top import TopModel, render

    if args.frames is not None and args.frames < 1:
        raise SystemExit("dacs: --frames: expected an integer >= 1")
    if not args.interval > 0:
        raise SystemExit("dacs: --interval: expected a number of seconds > 0")
    frames = 1 if args.once else args.frames
    stop = threading.Event()
    model = TopModel(functools.lru_cache(maxsize=None)(plugin_names))
    try:
        session = open_client(args.connect)
    except (ConnectionError, zenoh.ZError) as e:  # no router there
        raise SystemExit(f"dacs: top: no Zenoh router reachable at {args.connect or 'the default endpoint'}: "
                         f"{e}") from None
    except CredentialError as e:
        raise SystemExit(f"dacs: top: {e}") from None
    with session as s:
        sampler = BusSampler(s)
        try:
            model.update(sampler.sample())  # the first look: rates need two
            live = frames is None and not args.json and sys.stdout.isatty()
            if live:
                _live(model, sampler, args.interval, stop, Console(), render)
            else:
                console = Console(file=sys.stdout, force_terminal=False, no_color=True, highlight=False,
                                  width=max(PLAIN_WIDTH, Console().width), soft_wrap=False)
                n = 0
                while frames is None or n < frames:
                    if stop.wait(args.interval):
                        break
                    model.update(sampler.sample())
                    f = model.frame()
                    if args.json:
                        print(json.dumps(f.to_dict()), flush=True)
                    else:
                        console.print(render(f))
                        console.print()
                        sys.stdout.flush()
                    n += 1
        except KeyboardInterrupt:
            pass
        finally:
            sampler.close()
    return 0


def _live(model, sampler, interval, stop, console, render) -> None:
    from rich.live import Live

    with Live(render(model.frame()), console=console, auto_refresh=False, screen=False) as live:
        while not stop.wait(interval):
            model.update(sampler.sample())
            live.update(render(model.frame()), refresh=True)


def register(sub) -> None:
    top = sub.add_parser("top", help="live view of a running deployment: services, ticks/s, restarts, learning")
    connect_opts(top)
    top.add_argument("--once", action="store_true", help="print one frame and exit (no terminal needed)")
    top.add_argument("--frames", type=int, metavar="N", help="print N frames and exit (no terminal needed)")
    top.add_argument("--interval", type=float, default=1.0, metavar="S", help="seconds between frames (default 1)")
    top.set_defaults(fn=cmd_top)
