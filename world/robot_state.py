"""What a :class:`~world.sim.Simulation` keeps per robot, and the start stance."""
from __future__ import annotations

from .foot_friction import AnchorFriction
from .robot import N_LEGS, v_joint

# Horizontal start position (-1 rear, +1 front) of each leg: a diagonal stance, legs 0 and
# 2 rear, 1 and 3 front; all feet down. The scripted gaits start from it.
START_H = (-1, 1, -1, 1)
ALL_JOINTS = list(range(2 * N_LEGS))


class RobotState:
    """Per-robot state of a :class:`~world.sim.Simulation` (internal: the world and its mixins share it)."""

    __slots__ = ("name", "index", "body", "start_pos", "start_orn", "h_target", "v_target",
                 "disabled", "foot_factor", "drag", "work", "readings", "ground_ref",
                 "fallen", "pose0", "snapshot", "snapshot_readings", "feet", "plan", "plan_t",
                 "moving", "active", "force_of", "enabled", "forces", "kp", "kd", "friction",
                 "friction_snapshot", "fall_tick", "falls_total", "food_total", "reset_mark")

    def __init__(self, name: str, index: int):
        self.name = name
        self.index = index
        self.disabled: set[tuple[int, str]] = set()
        self.foot_factor: list[float | None] = [1.0] * N_LEGS
        self.drag = 0.0
        self.work = 0.0
        self.fallen = False
        self.feet = [v_joint(leg) for leg in range(N_LEGS)]
        # joint -> reference trajectory (start, delta, t_acc, duration, v_peak, delay)
        self.plan: dict[int, tuple] = {}
        self.plan_t = 0.0                 # s since the tick started
        self.moving = False               # some joint of this robot still follows a plan
        self.active: set[int] = set()     # joints whose plan has not been sent to its end
        self.force_of: dict[int, float] = {}
        self.enabled: list[int] = []
        self.forces: list[float] = []
        self.kp: list[float] = []
        self.kd: list[float] = []
        self.friction: AnchorFriction | None = None  # foot_contact = "anchor"
        self.friction_snapshot: tuple = ([], [])
        self.fall_tick: int | None = None  # the tick it last fell on, while fallen
        self.falls_total = 0
        self.food_total = 0
        self.reset_mark = False           # the next tick's readings say reset = True
