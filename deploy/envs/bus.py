"""A robot of a running ``dacs up`` deployment, for the environments: this process
is its external controller (``external_controller = "locomotion"`` in the
deployment file, ``deploy/envs/external.toml``).

The protocol is the bottom level's (``world/service.py``): declare the
controller's liveliness token; on ``sense(t)`` publish ``act(t)``; the world
steps once every robot with a live controller has acted. So the world waits
for the environment's ``step`` as it waits for a level, however long the
learner takes between steps (it resends ``sense(t)`` meanwhile; a resend of a
tick already seen is skipped).

* The first ``reset`` waits until the world waits for this controller: a resent
  ``sense(t)`` for the robot (about the world's ``resend_s``, 0.5 s). If the
  world has not stepped yet (t = 0) the robot stands at its start pose and the
  episode starts there, as in one process.
* Any other ``reset`` publishes ``reset`` and holds for one tick: the world puts
  the robot back before stepping it, and the episode starts from the readings
  after that held tick (``reset = True``).
* A message on the robot's ``sense`` key that does not decode is rejected,
  counted (:attr:`BusWorld.rejected`) and logged; the environment waits for the
  next one. No sense within ``timeout_s``, or the world's ``done``, raises.
"""
from __future__ import annotations

import atexit
import logging
import queue
import time
import weakref

import zenoh

from dacs_bus import keys
from dacs_bus.codec import Act, CodecError, Done, Reset, Sense, decode, encode, encoding_for_key
from dacs_bus.readings import Readings
from dacs_bus.service import RateLimitedLog
from deploy.security import open_client

log = logging.getLogger("dacs")
HOLD = [0, 0, 0, 0]
_OPEN: "weakref.WeakSet[BusWorld]" = weakref.WeakSet()


@atexit.register
def _close_all() -> None:
    """Close the sessions the user left open: the world then holds the robot."""
    for w in list(_OPEN):
        w.close()


class WorldGone(RuntimeError):
    """The world finished its run or stopped answering."""


class BusWorld:
    """Robot ``robot`` of the deployment whose router is at ``connect``; ``controller``:
    the name its ``external_controller`` declares. The session joins with that
    controller's credential (``<robot>.<controller>``: it may put the robot's ``act``
    and ``reset``) of the run on that port, or with ``credentials`` (a credential file
    of the run, ``deploy/security/__init__.py``)."""

    def __init__(self, connect: str | None, robot: str = "r0", controller: str = "locomotion",
                 timeout_s: float = 30.0, credentials: str | None = None):
        self.robot = keys.check_name("robot", robot)
        self.controller = keys.check_name("level", controller)
        self.robots = (self.robot,)
        self.timeout_s = float(timeout_s)
        self.rejected = 0
        self._rlog = RateLimitedLog(log)
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self.tick: int | None = None  # the tick whose act the world waits for
        # ConnectionError when no router answers or the credential does not fit
        self.session = open_client(connect, credentials=credentials, role=f"{robot}.{controller}")
        try:
            self._declared = [
                # called in Zenoh's own thread (indirect=False): no Python thread that would
                # hold the interpreter's exit while a session stays open
                self.session.declare_subscriber(keys.sense(robot), zenoh.handlers.Callback(self._on_sense,
                                                                                          indirect=False)),
                self.session.declare_subscriber(keys.ALL_DONE, zenoh.handlers.Callback(self._on_done, indirect=False)),
            ]
            self._act = self._publisher(keys.act(robot))
            self._reset = self._publisher(keys.reset(robot))
            self._declared += [self._act, self._reset]
            # last, once the subscriptions are in place: from now on the world waits for us
            self._declared.append(self.session.liveliness().declare_token(keys.alive(robot, controller)))
        except BaseException:
            self.session.close()
            raise
        _OPEN.add(self)

    def _publisher(self, key: str):
        """As a level's control traffic (``Service.publisher``): reliable, never dropped,
        named by its encoding (``dacs/act/v1``...)."""
        return self.session.declare_publisher(key, encoding=zenoh.Encoding(encoding_for_key(key)),
                                              congestion_control=zenoh.CongestionControl.BLOCK,
                                              reliability=zenoh.Reliability.RELIABLE, express=True)

    def _on_sense(self, sample) -> None:
        try:
            self._q.put(decode(sample.payload.to_bytes(), Sense))
        except CodecError as e:
            self.rejected += 1
            self._rlog.warning(str(sample.key_expr), f"environment: rejected message on {sample.key_expr}: {e}")
        except Exception as e:  # never raise into Zenoh's thread
            self.rejected += 1
            self._rlog.warning(str(sample.key_expr), f"environment: rejected message: {type(e).__name__}: {e}")

    def _on_done(self, sample) -> None:
        try:
            self._q.put(decode(sample.payload.to_bytes(), Done))
        except Exception:
            pass  # not a done message: nothing to act on

    def _next(self, after: int | None, resent: bool = False) -> Sense:
        """The next sense of a tick after ``after`` (``resent``: a resend of any tick)."""
        deadline = time.monotonic() + self.timeout_s
        while True:
            left = deadline - time.monotonic()
            try:
                m = self._q.get(timeout=max(left, 0.0))
            except queue.Empty:
                raise WorldGone(f"robot {self.robot}: no sense from the world within {self.timeout_s:g} s "
                                f"(after tick {after}); expected a running `dacs up` whose robot {self.robot!r} "
                                f"has external_controller = {self.controller!r}") from None
            if isinstance(m, Done):
                raise WorldGone(f"robot {self.robot}: the world finished its run at tick {m.tick}")
            if m.robot != self.robot:
                self.rejected += 1
                continue
            if (resent and m.resend) or (not resent and (after is None or m.tick > after)):
                return m

    def _readings(self, s: Sense) -> Readings:
        return Readings.from_wire(s.readings)  # ReadingsError (a ValueError) names the field

    def reset(self, seed: int | None = None) -> dict[str, Readings]:
        """The robot at its start pose (``seed``: the world's own seed holds; unused)."""
        if self.tick is None:
            s = self._next(None, resent=True)  # the world now waits for our act(s.tick)
            if s.tick == 0:
                self.tick = 0
                return {self.robot: self._readings(s)}
            self.tick = s.tick
        self._reset.put(encode(Reset(tick=self.tick)))
        while True:  # held ticks until the world has put the robot back
            self._act.put(encode(Act(tick=self.tick, robot=self.robot, action=list(HOLD))))
            s = self._expect_next()
            if s.readings.get("reset") is True:
                return {self.robot: self._readings(s)}

    def _expect_next(self) -> Sense:
        s = self._next(self.tick)
        if s.tick != self.tick + 1:
            raise WorldGone(f"robot {self.robot}: the world stepped from tick {self.tick} to {s.tick} without this "
                            f"controller's act (did its liveliness token {keys.alive(self.robot, self.controller)} "
                            f"lapse?)")
        self.tick = s.tick
        return s

    def step(self, actions: dict) -> dict[str, Readings]:
        if self.tick is None:
            raise RuntimeError("step before reset: call reset() first")
        action = [int(a) for a in actions[self.robot]]
        self._act.put(encode(Act(tick=self.tick, robot=self.robot, action=action)))
        return {self.robot: self._readings(self._expect_next())}

    def close(self) -> None:
        _OPEN.discard(self)
        for d in reversed(self._declared):
            try:
                d.undeclare()
            except Exception:
                pass
        self._declared.clear()
        if self.session is not None:
            try:
                self.session.close()
            except Exception:
                pass
            self.session = None
