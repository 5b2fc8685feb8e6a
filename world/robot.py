"""The quadruped of Digney & Gupta (paper Sec. III, Fig. 5) as a PyBullet multibody.

Geometry (SI units; body frame: x forward, y left, z up):

* body: a box 40 x 24 x 4 cm (``body_half_extents`` 0.20, 0.12, 0.02 m), 1.2 kg; with
  the legs the robot weighs 1.48 kg;
* four legs mounted under the body at (+-``hip_x``, +-``hip_y``) = (+-0.14, +-0.08) m:
  leg0 front right, leg1 front left, leg2 rear left, leg3 rear right (paper's numbering);
* each leg: a horizontal prismatic actuator (axis = body x, positive = toward the
  front; carriage 0.02 kg) carrying a vertical prismatic actuator (axis = body -z,
  positive = extended = foot down; rod + foot 0.05 kg) that ends in a box foot
  7 x 7 x 2 cm, the only colliding part of a leg. Stroke centre = joint position 0;
  strokes ``h_stroke`` = ``v_stroke`` = 4 cm, joint limits +-2 cm;
* with all feet extended on flat ground the belly is ``clearance`` = 3.5 cm above the
  ground; a retracted foot is 0.5 cm *above* the belly plane. Hence a lifted foot cannot
  catch the body: lifting both feet of one side, both front feet or three feet puts the
  belly on the ground (the paper's loss of balance), while one foot or a diagonal pair
  may be lifted (the line between two diagonal feet passes through the centre of
  gravity; the 7 cm feet give the stance a margin of about 3.8 cm).

Actuators (see :mod:`world.sim`): position motors following a trapezoidal reference
(horizontal 0.45 m/s, 5 m/s^2, 30 N; vertical extension 0.6 m/s, 20 m/s^2, retraction
0.45 m/s, 12 m/s^2 starting 0.06 s into the tick, 60 N). The limited horizontal
acceleration keeps the body from rocking over the diagonal support line (tipping needs
a > g * margin / height = 9.81 * 0.038 / 0.055 = 6.8 m/s^2); the fast extension and the
delayed retraction let a landing pair take the load before the other pair lets go.

Friction: feet 0.5 along the body's forward axis and a tenth of that across it
(Bullet's ``anisotropicFriction``), like skids; Bullet multiplies it by the surface's
friction (1.0 for the default ground); the belly 0.3. The world's default friction
model is Bullet's pyramid (``cone_friction = false``, docs/world.md). A tank turn
with fore-aft legs needs the feet to slide sideways; with
isotropic friction (``foot_lateral`` = 1) the scripted turns gave only 0-12 deg per
cycle, depending on the heading (Bullet's friction directions are world-aligned),
while with the skids they give 39-44 deg per cycle at every heading, and forward /
backward 8.1-8.4 cm per cycle (measured at headings 0-75 deg; with the cone and
friction 1.0, world/flat_cone.toml: 19-55 deg and 7.7-9.6 cm). The price: on a side slope
steeper than about 3 deg (tan = 0.05) the robot slides sideways (on a 10 deg ramp,
24 cm per tick); facing up a 20 deg slope it holds (0.14 mm per tick).

Only the body and the four feet collide; the legs' links do not collide with each other
or with the body (no self collision).
"""

from __future__ import annotations

from dataclasses import dataclass

import pybullet as p

# Leg action vocabulary (paper Eqs. 11-12). Index into this tuple per leg per tick.
ACTIONS = ("hold", "v_ex", "v_rt", "h_ex", "h_rt")
HOLD, V_EX, V_RT, H_EX, H_RT = range(5)

LEG_NAMES = ("front_right", "front_left", "rear_left", "rear_right")
# (sign of x, sign of y) of each leg's hip in the body frame.
LEG_SIGNS = ((1, -1), (1, 1), (-1, 1), (-1, -1))
N_LEGS = 4

_LEG_COLOURS = (
    (0.85, 0.2, 0.2, 1.0),   # leg0 red
    (0.2, 0.65, 0.2, 1.0),   # leg1 green
    (0.2, 0.35, 0.9, 1.0),   # leg2 blue
    (0.9, 0.75, 0.1, 1.0),   # leg3 yellow
)


@dataclass(frozen=True)
class QuadrupedParams:
    """Mechanical and actuator parameters (SI units). See the module docstring."""

    body_half_extents: tuple[float, float, float] = (0.20, 0.12, 0.02)
    body_mass: float = 1.2            # kg
    hip_x: float = 0.14               # m, |x| of the hips
    hip_y: float = 0.08               # m, |y| of the hips (inside the body's footprint)
    h_stroke: float = 0.04            # m, full horizontal stroke (limits +-h_stroke/2)
    v_stroke: float = 0.04            # m, full vertical stroke (limits +-v_stroke/2)
    clearance: float = 0.035          # m, belly height over flat ground, feet extended
    foot_half_extents: tuple[float, float, float] = (0.035, 0.035, 0.01)
    h_link_mass: float = 0.02         # kg, horizontal carriage
    foot_mass: float = 0.05           # kg, vertical rod + foot
    h_force: float = 30.0             # N, horizontal actuator force limit
    v_force: float = 60.0             # N, vertical actuator force limit
    h_speed: float = 0.45             # m/s, horizontal actuator speed limit
    v_speed: float = 0.6              # m/s, vertical actuator speed limit
    h_accel: float = 5.0              # m/s^2, horizontal reference acceleration limit
    v_accel: float = 20.0             # m/s^2, vertical reference acceleration limit
    lift_speed: float = 0.45          # m/s, vertical speed when retracting (lifting the foot)
    lift_accel: float = 12.0          # m/s^2, vertical acceleration when retracting
    lift_delay: float = 0.06          # s, a retraction starts this long after the tick starts
    position_gain: float = 0.5        # PyBullet POSITION_CONTROL gains (tracking the reference)
    velocity_gain: float = 1.0
    foot_friction: float = 0.5        # along the body x axis; x the surface's friction (Bullet)
    foot_lateral: float = 0.1         # factor on the feet's friction across the body (y)
    body_friction: float = 0.3
    fault_damping: float = 0.05       # N s/m, joint damping of a disabled (free) actuator

    @property
    def h_limit(self) -> float:
        return self.h_stroke / 2.0

    @property
    def v_limit(self) -> float:
        return self.v_stroke / 2.0

    @property
    def total_mass(self) -> float:
        return self.body_mass + N_LEGS * (self.h_link_mass + self.foot_mass)

    @property
    def stand_height(self) -> float:
        """Body-centre height over flat ground with all feet extended (m)."""
        return self.clearance + self.body_half_extents[2]


def h_joint(leg: int) -> int:
    """Joint (= link) index of ``leg``'s horizontal actuator."""
    return 2 * leg


def v_joint(leg: int) -> int:
    """Joint (= link) index of ``leg``'s vertical actuator (its link is the foot)."""
    return 2 * leg + 1


def build_quadruped(client: int, params: QuadrupedParams, position, orientation) -> int:
    """Create the quadruped multibody in ``client``; returns its body id.

    Joint positions start at 0 (stroke centre); the caller sets the start pose.
    """
    hx, hy, hz = params.body_half_extents
    fx, fy, fz = params.foot_half_extents
    # Foot bottom relative to the belly plane at vertical joint position 0.
    d0 = params.clearance - params.v_limit
    foot_centre_z = -d0 + fz
    body_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[hx, hy, hz], physicsClientId=client)
    body_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[hx, hy, hz],
                                   rgbaColor=[0.55, 0.55, 0.6, 1.0], physicsClientId=client)
    foot_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[fx, fy, fz],
                                      collisionFramePosition=[0, 0, foot_centre_z],
                                      physicsClientId=client)
    rod_half = 0.5 * (hz + d0)     # visual rod from the body's middle down to the foot
    masses, cols, viss, poss, parents, types, axes, inert = [], [], [], [], [], [], [], []
    for leg, (sx, sy) in enumerate(LEG_SIGNS):
        colour = _LEG_COLOURS[leg]
        carriage_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.02, 0.012, 0.004],
                                           visualFramePosition=[0, 0, -0.004],
                                           rgbaColor=colour, physicsClientId=client)
        foot_vis = p.createVisualShapeArray(
            shapeTypes=[p.GEOM_BOX, p.GEOM_BOX],
            halfExtents=[[0.006, 0.006, rod_half], [fx, fy, fz]],
            visualFramePositions=[[0, 0, hz - rod_half], [0, 0, foot_centre_z]],
            rgbaColors=[colour, colour],
            physicsClientId=client)
        # horizontal carriage, hinged under the body
        masses.append(params.h_link_mass)
        cols.append(-1)
        viss.append(carriage_vis)
        poss.append([sx * params.hip_x, sy * params.hip_y, -hz])
        parents.append(0)
        types.append(p.JOINT_PRISMATIC)
        axes.append([1, 0, 0])
        inert.append([0, 0, 0])
        # vertical rod + foot
        masses.append(params.foot_mass)
        cols.append(foot_col)
        viss.append(foot_vis)
        poss.append([0, 0, 0])
        parents.append(len(masses) - 1)  # 1-based parent index: the carriage just added
        types.append(p.JOINT_PRISMATIC)
        axes.append([0, 0, -1])
        inert.append([0, 0, foot_centre_z])
    n = len(masses)
    body = p.createMultiBody(
        baseMass=params.body_mass,
        baseCollisionShapeIndex=body_col,
        baseVisualShapeIndex=body_vis,
        basePosition=position,
        baseOrientation=orientation,
        linkMasses=masses,
        linkCollisionShapeIndices=cols,
        linkVisualShapeIndices=viss,
        linkPositions=poss,
        linkOrientations=[[0, 0, 0, 1]] * n,
        linkInertialFramePositions=inert,
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
        linkParentIndices=parents,
        linkJointTypes=types,
        linkJointAxis=axes,
        physicsClientId=client,
    )
    # (PyBullet ignores lateralFriction when changeDynamics also gets damping arguments,
    # so each property is set in its own call.)
    p.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=params.body_friction, physicsClientId=client)
    for leg in range(N_LEGS):
        p.changeDynamics(body, h_joint(leg), jointLowerLimit=-params.h_limit,
                         jointUpperLimit=params.h_limit, physicsClientId=client)
        p.changeDynamics(body, v_joint(leg), jointLowerLimit=-params.v_limit,
                         jointUpperLimit=params.v_limit, physicsClientId=client)
        p.changeDynamics(body, v_joint(leg), lateralFriction=params.foot_friction,
                         physicsClientId=client)
        p.changeDynamics(body, v_joint(leg), anisotropicFriction=[1.0, params.foot_lateral, 1.0],
                         physicsClientId=client)
    return body
