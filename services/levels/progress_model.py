"""A learned one-step model of each mode's progress, to guide exploration.

Per posture state ``s`` and mode ``c``, the body's progress along ``c`` made by
one transition (``dx`` or ``dyaw`` in the mode's direction, in step minimums)
is modelled as additive over the legs' commands:
``p^c(s, u) = sum_leg B[s, c, leg, a_leg]``, fitted by LMS on every
transition out of ``s`` (all modes at once, from the one motion; and from the
mirror images while the body is intact). Within one posture the feet on the
ground are fixed, so a leg's push moves the body much the same whatever the
other legs do: additivity is the physics to first order, and it lets the
model predict the 81 actions of a state from the few tried there.

What it is for: when a gait stalls, exploring by Eq. 3's zeta alone is a
random walk, and a turn that needs several legs pushing the right way is
rarely hit. ``stall_guide`` adds ``weight * p^c(s, u)`` to the scores while
exploring a stall, so the pushes that made progress along ``c`` anywhere in
the run (a forward period's data teaches the turns too) are tried first. It
does not enter the evaluations or the trace: the TD rule still decides what
is good.
"""
from __future__ import annotations

import numpy as np

N_MODES, N_LEGS, N_OPTIONS = 4, 4, 5


class ProgressModel:
    def __init__(self, lr_min: float = 0.1, clip: float = 3.0) -> None:
        if not 0.0 < lr_min <= 1.0 or clip <= 0:
            raise ValueError("need 0 < lr_min <= 1 and clip > 0")
        self.lr_min, self.clip = float(lr_min), float(clip)
        self.index: dict[tuple, int] = {}
        self.B = np.zeros((8, N_MODES, N_LEGS, N_OPTIONS))
        self.n = np.zeros(8, dtype=np.int64)
        u = np.arange(N_OPTIONS ** N_LEGS)
        self._digits = np.stack([(u // N_OPTIONS ** i) % N_OPTIONS for i in range(N_LEGS)])  # (leg, u)

    def _row(self, s: tuple, add: bool) -> int | None:
        r = self.index.get(s)
        if r is None and add:
            r = self.index[s] = len(self.index)
            if r == self.B.shape[0]:
                self.B = np.concatenate([self.B, np.zeros_like(self.B)])
                self.n = np.concatenate([self.n, np.zeros_like(self.n)])
        return r

    def update(self, s: tuple, u: int, progress) -> None:
        """One transition: ``progress`` per mode, in step minimums."""
        r = self._row(s, True)
        d = self._digits[:, int(u)]
        legs = np.arange(N_LEGS)
        pred = self.B[r, :, legs, d].sum(axis=0)                     # (modes,)
        target = np.clip(np.asarray(progress, dtype=float), -self.clip, self.clip)
        lr = max(self.lr_min, 1.0 / (1.0 + self.n[r]))
        self.B[r, :, legs, d] += lr * (target - pred) / N_LEGS
        self.n[r] += 1

    def predict(self, s: tuple, mode: int, actions: np.ndarray) -> np.ndarray:
        """Predicted progress along ``mode`` of each of ``actions`` in ``s`` (0 if unseen)."""
        r = self._row(s, False)
        if r is None:
            return np.zeros(len(actions))
        d = self._digits[:, actions]                                   # (leg, k)
        return self.B[r, mode][np.arange(N_LEGS)[:, None], d].sum(axis=0)

    def state_dict(self) -> dict:
        k = len(self.index)
        return {"states": [list(s) for s in self.index], "B": self.B[:k].astype("<f8").tobytes(),
                "n": self.n[:k].astype("<i8").tobytes()}

    def load_state_dict(self, d: dict) -> None:
        states = [tuple(s) for s in d["states"]]
        k = len(states)
        cap = max(8, k)
        self.index = {s: i for i, s in enumerate(states)}
        self.B = np.zeros((cap, N_MODES, N_LEGS, N_OPTIONS))
        self.B[:k] = np.frombuffer(d["B"], dtype="<f8").reshape(k, N_MODES, N_LEGS, N_OPTIONS)
        self.n = np.zeros(cap, dtype=np.int64)
        self.n[:k] = np.frombuffer(d["n"], dtype="<i8")
