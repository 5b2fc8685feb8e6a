"""The world service over the bus: lockstep with a scripted controller process
and with this test as the second robot's controller; invalid actions; a robot
whose controller disappears holds while the other goes on; faults."""
from __future__ import annotations

import math
import queue
import time

import msgpack
import pytest

from dacs_bus import keys
from dacs_bus.codec import Act, Fault, Sense, decode, encode
from deploy.security import open_client

from .conftest import HERE, wait_for

pytestmark = pytest.mark.bus


class Controller:
    """This test process as r1's controller, on the real bus."""

    def __init__(self, endpoint: str):
        self.s = open_client(endpoint, role="drive")  # r1's controller, and faults
        self.q: queue.SimpleQueue = queue.SimpleQueue()
        self.sub = self.s.declare_subscriber(keys.sense("r1"), lambda smp: self.q.put(smp.payload.to_bytes()))
        self.sub0 = self.s.declare_subscriber(keys.sense("r0"), lambda smp: self.last0.append(smp.payload.to_bytes()))
        self.last0: list[bytes] = []
        self.seen = -1
        self.token = self.s.liveliness().declare_token(keys.alive("r1", "locomotion"))

    def next_sense(self, timeout=10.0) -> Sense:
        """The next tick's sense (a resend counts when we missed the original)."""
        while True:
            m = decode(self.q.get(timeout=timeout), Sense)
            if m.tick > self.seen:
                self.seen = m.tick
                return m

    def act(self, tick: int, action) -> None:
        self.s.put(keys.act("r1"), encode(Act(tick=tick, robot="r1", action=list(action))))

    def r0_tick(self) -> int:
        return decode(self.last0[-1], Sense).tick

    def r0_sense_from(self, tick: int, timeout=10.0) -> Sense:
        """r0's first sense of ``tick`` or later that we received (r0 steps in
        lockstep with r1; our subscription may have missed the earliest ones)."""
        def find():
            return next((m for m in map(lambda raw: decode(raw, Sense), list(self.last0))
                         if m.tick >= tick), None)
        wait_for(lambda: find() is not None, timeout, what=f"r0's sense of tick {tick}")
        return find()

    def in_lockstep(self, quiet=0.75, timeout=30.0) -> Sense:
        """The latest sense once the world waits for our act: until it has seen our
        liveliness token it steps without us and queues a sense every tick."""
        s = self.next_sense(timeout)
        end = time.monotonic() + timeout
        last_new = time.monotonic()
        while time.monotonic() - last_new < quiet:
            assert time.monotonic() < end, "the world never waited for r1's controller"
            try:
                m = decode(self.q.get(timeout=0.05), Sense)
            except queue.Empty:
                continue
            if m.tick > self.seen:
                self.seen, s, last_new = m.tick, m, time.monotonic()
        return s

    def close(self):
        self.s.close()


def health(s, name):
    for rep in s.get(keys.health(name), timeout=3.0):
        if rep.ok:
            return msgpack.unpackb(rep.ok.payload.to_bytes(), raw=False)
    raise AssertionError(f"no health reply from {name}")


def test_lockstep_invalid_action_fault_and_dead_controller(up_factory):
    up = up_factory(HERE / "deployments" / "two_robots.toml", "--drive")
    wait_for(lambda: "ready" in up.output(), 60, what="ready")
    c = Controller(up.endpoint)
    try:
        from world.scripted_gaits import GAITS

        # the world waits for our act(t) each tick: walk r1 forward over the bus,
        # while r0's scripted controller process turns it on the spot
        s = c.in_lockstep()
        x0, t0 = s.readings["pose"][0], s.tick
        for i in range(16):
            c.act(s.tick, GAITS["forward"][i % 4])
            s = c.next_sense()
        assert s.tick == t0 + 16, "the world stepped without waiting for us"
        walked = s.readings["pose"][0] - x0
        assert walked > 0.2, f"r1 walked {walked:.3f} m in 4 cycles"
        first, last = c.r0_sense_from(t0), c.r0_sense_from(s.tick)
        assert last.tick - first.tick >= 12, (first.tick, last.tick)
        turned = math.remainder(last.readings["pose"][5] - first.readings["pose"][5], math.tau)
        assert turned > 0.3, f"r0 turned {turned:.2f} rad left in about 4 cycles"

        for _ in range(3):  # all feet down first: a diagonal stance alone would tip slowly
            c.act(s.tick, [1, 1, 1, 1])
            s = c.next_sense()
        # an invalid action (5 legs) is rejected and counted; r1 holds for that tick
        before = health(c.s, "world")["rejects"].get(keys.act("r1"), 0)
        pose = s.readings["pose"]
        c.act(s.tick, [0, 0, 0, 0, 0])
        s = c.next_sense()
        assert health(c.s, "world")["rejects"].get(keys.act("r1"), 0) == before + 1
        assert s.readings["pose"][:2] == pytest.approx(pose[:2], abs=5e-3)  # held (the body may settle)
        c.act(s.tick, [9, 0, 0, 0])  # out of range: rejected too
        s = c.next_sense()
        assert health(c.s, "world")["rejects"].get(keys.act("r1"), 0) == before + 2

        # our controller disappears: r1 holds still while r0 goes on
        pose, legs = s.readings["pose"], s.readings["pos"]
        c.token.undeclare()
        t0 = c.r0_tick()
        wait_for(lambda: c.r0_tick() > t0 + 50, 20, what="r0 ticking without r1's controller")
        latest = decode(c.q.get(timeout=5.0), Sense)
        while latest.tick < s.tick + 60:  # the world goes on sensing r1 every tick
            latest = decode(c.q.get(timeout=5.0), Sense)
        # over 60 ticks its actuators hold (the body creeps on its skidding feet: 0.12 m
        # in a second of ~600 ticks, measured; walking 60 ticks would carry it ~0.7 m)
        assert [x for leg in latest.readings["pos"] for x in leg] == pytest.approx(
            [x for leg in legs for x in leg], abs=2e-3)
        assert latest.readings["pose"][:2] == pytest.approx(pose[:2], abs=0.1)
        assert health(c.s, "r0.locomotion")["state"] == "running"

        # back again: the world resends sense to r1 and waits for it once more
        c.token = c.s.liveliness().declare_token(keys.alive("r1", "locomotion"))
        while True:
            s = decode(c.q.get(timeout=5.0), Sense)
            if s.resend:
                break
        # a fault message disables r1's leg0 horizontal actuator from the next step
        c.s.put(keys.fault("r1"), encode(Fault(tick=s.tick, leg=0, direction="h", disabled=True)))
        c.act(s.tick, [0, 0, 0, 0])
        s = c.next_sense()
        c.act(s.tick, [0, 0, 0, 0])
        s = c.next_sense()
        assert [0, "h"] in s.readings["faults"]

    finally:
        c.close()
