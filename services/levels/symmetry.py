"""The quadruped's mirror symmetries, for learning from mirrored experience.

The robot (``world/robot.py``) is symmetric under two reflections of its body
frame (x forward, y left), and so under their product:

* ``lr`` (y -> -y): leg0 (front right) <-> leg1 (front left), leg2 <-> leg3;
  actions and positions unchanged; the yaw changes sign, so a left turn
  becomes a right turn and forward/backward stay;
* ``fb`` (x -> -x): leg0 <-> leg3, leg1 <-> leg2; the horizontal axis flips
  (``h_ex`` <-> ``h_rt``, ``pos_h`` and ``force_h`` change sign); forward and
  backward swap and so do the turns (a reflection reverses the sense of
  rotation);
* ``rot`` (both, a half turn about z): leg0 <-> leg2, leg1 <-> leg3, the
  horizontal axis flips; forward and backward swap, the turns stay.

A transition (s, u, w) judged by the drive for every mode maps to a
transition of the mirrored robot, judged for the mirrored modes: the drive's
net-progress sums mirror along (dx and dyaw change sign as above). Feeding
the mirror images to the learner as well (paper Eqs. 4-8 on each) is
data augmentation: a right-turn gait found by chance becomes a left-turn
gait, a forward gait a backward one. It only holds while the body is
symmetric: the locomotion level stops it as soon as the world reports a
failed actuator (the ``faults`` reading).

States are the locomotion level's quantized vectors (:data:`FEATURE_LAYOUTS`
name where each leg block keeps its horizontal readings); actions are joint
ints, leg0 the least significant base-5 digit (:mod:`services.abm.actions`).
"""
from __future__ import annotations

from ..abm.actions import H_EX, H_RT, N_LEGS, N_OPTIONS

#: per mirror: (leg permutation, horizontal axis flipped, mode permutation)
#: modes in the order of the gait drive: forward, backward, left, right.
MIRRORS: dict[str, tuple[tuple[int, ...], bool, tuple[int, ...]]] = {
    "lr": ((1, 0, 3, 2), False, (0, 1, 3, 2)),
    "fb": ((3, 2, 1, 0), True, (1, 0, 3, 2)),
    "rot": ((2, 3, 0, 1), True, (1, 0, 2, 3)),
}
#: per state layout: the indices, within one leg's block, of signed horizontal readings
FEATURE_LAYOUTS: dict[str, tuple[int, ...]] = {
    "paper": (1, 3),    # (force_v, force_h, pos_v, pos_h)
    "contact": (2,),    # (force_v, pos_v, pos_h)
    "posture": (1,),    # (pos_v, pos_h)
}
_H_FLIP = {H_EX: H_RT, H_RT: H_EX}


def mirror_state(state: tuple[int, ...], mirror: str, layout: str) -> tuple[int, ...]:
    """The mirrored robot's quantized state (leg blocks permuted, horizontal signs flipped)."""
    perm, flip, _ = MIRRORS[mirror]
    n = len(state) // N_LEGS
    signed = FEATURE_LAYOUTS[layout] if flip else ()
    out: list[int] = []
    for leg in range(N_LEGS):
        block = list(state[perm[leg] * n:(perm[leg] + 1) * n])
        for i in signed:
            block[i] = -block[i]
        out += block
    return tuple(out) + tuple(state[N_LEGS * n:])


def mirror_action(u: int, mirror: str) -> int:
    """The mirrored joint action (legs permuted; ``h_ex`` <-> ``h_rt`` when x flips)."""
    perm, flip, _ = MIRRORS[mirror]
    digits = [(u // N_OPTIONS ** i) % N_OPTIONS for i in range(N_LEGS)]
    out = 0
    for leg in range(N_LEGS - 1, -1, -1):
        d = digits[perm[leg]]
        out = out * N_OPTIONS + (_H_FLIP.get(d, d) if flip else d)
    return out


def mirror_mode(mode: int, mirror: str) -> int:
    return MIRRORS[mirror][2][mode]


def mirror_values(values: tuple, mirror: str) -> tuple:
    """A per-mode tuple for the mirrored transition: mode m' = mirror(m) gets m's value."""
    modes = MIRRORS[mirror][2]
    out = list(values)
    for m, v in enumerate(values):
        out[modes[m]] = v
    return tuple(out)


def mirror_verdicts(verdicts: tuple[bool, ...], mirror: str) -> tuple[bool, ...]:
    """Per mode, the verdict the mirrored transition gets: mode m' = mirror(m) was
    performed there iff m was performed here."""
    return tuple(bool(v) for v in mirror_values(tuple(verdicts), mirror))


def parse_mirrors(spec: str | list) -> tuple[str, ...]:
    """``"none"`` | ``"all"`` | a mirror name | a list of names -> mirror names."""
    if spec in ("none", None, False):
        return ()
    if spec in ("all", True):
        return tuple(MIRRORS)
    names = [spec] if isinstance(spec, str) else list(spec)
    bad = [n for n in names if n not in MIRRORS]
    if bad or not names:
        raise ValueError(f"symmetry: expected 'none', 'all' or some of {sorted(MIRRORS)}, got {spec!r}")
    return tuple(dict.fromkeys(names))
