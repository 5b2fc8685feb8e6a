"""Progress shaping of the goal reinforcement, for the locomotion ABM.

The drive's r_g (Eq. 15) is 0 or -R_g: nothing tells the learner that a push
brought the body half way to a step. Potential-based shaping (Ng, Harada &
Russell 1999) adds ``weight * (gamma * Phi(after) - Phi(before))`` to each
mode's r_g, with ``Phi`` the mode's net progress toward its next step as a
fraction of the step (``sum along / minimum``, clipped to [-2, 1]; clipping
it at 0, so that paying off a debt earned nothing, was worse: 4 seeds, intact
costs 10.9/10.6/9.0/5.4 against 5.8/5.9/5.9/5.8) and ``Phi = 0`` after a
performed step (the episode of Eq. 6 ends there). In the discounted return of
a step the added terms telescope to
``-weight * Phi`` at the step's start, the same for every policy from there, so
the best policy is unchanged; the credit for progress only comes earlier, on
the transitions that made it.

The progress is the drive's own bookkeeping (:meth:`GaitDriveLevel.judge_transition`),
replayed here on the body motion the level senses, with the same thresholds
(``judge`` parameters, default the drive's defaults: keep them equal to the
deployment's drive). The drive's verdicts resynchronise it: a mode the drive
judged performed restarts here too. The learning trace's r_t and the step costs
stay the paper's (unshaped) reinforcement; only the learner sees the shaping.
"""
from __future__ import annotations

from .gait_drive import GaitDriveLevel


class ProgressShaping:
    def __init__(self, weight: float, gamma: float, judge: dict | None = None) -> None:
        if weight < 0:
            raise ValueError(f"shaping: expected a weight >= 0, got {weight!r}")
        self.weight, self.gamma = float(weight), float(gamma)
        self.judge = GaitDriveLevel(dict(judge or {}), seed=0)

    def potentials(self, faulty: bool = False) -> list[float]:
        return [min(max(along / self.judge.step_minimum(m, faulty), -2.0), 1.0)
                for m, (along, _) in enumerate(self.judge.acc)]

    def transition(self, motion, belly: bool, verdicts: tuple, switched: bool,
                   faulty: bool = False) -> tuple[float, ...]:
        """The shaping term per mode for one transition judged ``verdicts`` by the
        drive; ``switched``: the drive switched gait after it (progress restarts);
        ``faulty``: an actuator has failed (the drive's ``faulty`` thresholds)."""
        before = self.potentials(faulty)
        mine = self.judge.judge_transition(motion, belly, faulty)
        for m, v in enumerate(verdicts):
            if v and not mine[m]:  # out of step with the drive (e.g. after a restart): resynchronise
                self.judge.acc[m] = [0.0, 0.0]
        after = [0.0 if v else phi for v, phi in zip(verdicts, self.potentials(faulty))]
        if switched:
            self.judge.reset_progress()
        return tuple(self.weight * (self.gamma * a - b) for a, b in zip(after, before))

    def state_dict(self) -> dict:
        return self.judge.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.judge.load_state_dict(state)
