"""Scripted gaits as data: 4-frame cycles of per-leg action indices (cf. paper Tables 1-2).

Each gait is a list of frames; a frame is [a0, a1, a2, a3], one index into
:data:`world.robot.ACTIONS` per leg (leg0 front right, leg1 front left, leg2 rear left,
leg3 rear right). All four are diagonal trots: pair A = legs 0 and 2, pair B = legs 1
and 3. In a cycle, pair A lifts while B lands (frame 1), A swings in the air while B
pushes the body on the ground (frame 2), A lands while B lifts (frame 3), A pushes while
B swings (frame 4). Forward: the stance pair pushes toward the rear; backward: toward the
front; left / right turn (tank turn): the stance pair's right leg and left leg push in
opposite directions (left turn: right legs toward the rear, left legs toward the front).

They start cleanly from the start pose (:data:`world.sim.START_H`: legs 0, 2 rear, legs
1, 3 front, all feet down). Use them as scripted controllers: ``GAITS[name][t % 4]``.

Measured per cycle on flat ground (``python -m deploy.bench.physics --gaits`` and headings 0-75
deg): forward 8.1-8.4 cm, backward 8.1-8.3 cm, left turn +39 to +44 deg, right turn -39
to -43 deg; a push frame moves the body 4.2-4.4 cm; the belly never touches. (With
Bullet's friction cone and friction 1.0, world/flat_cone.toml: 7.7-9.6 cm, 19-55 deg.)
"""

from __future__ import annotations

from .robot import H_EX, H_RT, HOLD, V_EX, V_RT

GAITS: dict[str, list[list[int]]] = {
    "forward": [
        [V_RT, V_EX, V_RT, V_EX],
        [H_EX, H_RT, H_EX, H_RT],
        [V_EX, V_RT, V_EX, V_RT],
        [H_RT, H_EX, H_RT, H_EX],
    ],
    "backward": [
        [V_EX, V_RT, V_EX, V_RT],
        [H_EX, H_RT, H_EX, H_RT],
        [V_RT, V_EX, V_RT, V_EX],
        [H_RT, H_EX, H_RT, H_EX],
    ],
    "left": [
        [V_RT, V_EX, V_RT, V_EX],
        [H_EX, H_EX, H_RT, H_RT],
        [V_EX, V_RT, V_EX, V_RT],
        [H_RT, H_RT, H_EX, H_EX],
    ],
    "right": [
        [V_RT, V_EX, V_RT, V_EX],
        [H_RT, H_RT, H_EX, H_EX],
        [V_EX, V_RT, V_EX, V_RT],
        [H_EX, H_EX, H_RT, H_RT],
    ],
}

# Careless sequences that lose balance (belly on the ground): both feet of one side up,
# or three feet up.
CARELESS: dict[str, list[list[int]]] = {
    "right_side_up": [[V_RT, HOLD, HOLD, V_RT]],
    "left_side_up": [[HOLD, V_RT, V_RT, HOLD]],
    "front_up": [[V_RT, V_RT, HOLD, HOLD]],
    "three_up": [[V_RT, V_RT, V_RT, HOLD]],
}

HOLD_ALL: list[int] = [HOLD, HOLD, HOLD, HOLD]
