"""What an Adaptive Behaviour Module calls on its learner: the :class:`Learner`
protocol and the :class:`Outcome` of a judged transition (the learners register in
:mod:`services.abm.learners`).

Equation numbers refer to Digney & Gupta 1993 (docs/paper.md). The ABM owns Eq. 1:
it sums ``r_t = a_e r_e + a_g r_g + a_s r_s`` (in that order) per judged
command, ``r_g`` supplied by the level above for that command, and hands the
learner ``r_t``; the learner knows neither the weights nor ``R_g``. A learner
keeps one evaluation function ``Q^c`` per command ``c`` (Eq. 9) and learns it
by TD (Eqs. 3-8); its options are one frozen parameter dataclass
(:class:`~services.abm.learner.TDParams`,
:class:`~services.abm.hybrid.HybridParams`), parsed from a deployment's
``learner = {...}`` table by :func:`services.abm.learners.learner_params`.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from .statekeys import Key


class Outcome(NamedTuple):
    """One command's judgement of a real transition: its total reinforcement
    ``r_t`` (Eq. 1, already summed) and whether the transition performed the
    command (then ``Q_virtual = 0``, Eq. 6)."""

    command: Key
    r_t: float
    performed: bool


@runtime_checkable
class Learner(Protocol):
    """The learner of an ABM (implemented by :class:`TDLearner`, :class:`HybridLearner`).

    Commands and states are hashable keys (ints, tuples of ints; numpy values
    are normalised, :mod:`services.abm.statekeys`); actions are ints in
    ``0..n_actions-1``. All randomness comes from the learner's own seeded RNG,
    part of :meth:`state_dict`.
    """

    gamma: float
    """The discount of Eq. 4 (e.g. for potential-based shaping with the same gamma)."""

    def act(self, command: Key, state: Key, *, afresh: bool = False) -> int:
        """Eq. 3 with exploration: ``u* = argmax_u (Q^c[s,u] + zeta)`` over the allowed
        actions, zeta decaying in the exploration index of (command, state);
        ``afresh``: explore as in an unvisited state (index 0)."""
        ...

    def greedy(self, command: Key, state: Key) -> int:
        """Eq. 3 with zeta = 0: the greedy allowed action (lowest index among ties);
        uses no randomness."""
        ...

    def update(self, s: Key, u: int, w: Key, outcomes: Sequence[Outcome]) -> None:
        """One real transition ``s --u--> w`` judged for one or several commands:
        Eqs. 4-8 on each ``outcome.command``'s ``Q^c`` in order, with ``outcome.r_t``
        and ``Q_virtual = 0`` when ``outcome.performed`` (Eq. 6), else
        ``max_u Q^c[w, u]`` (Eq. 5); each counts in (command, s)'s exploration index."""
        ...

    def readapt(self) -> None:
        """Restart the step-size and exploration schedules, keep the evaluations
        (e.g. when an actuator fails)."""
        ...

    def forget_allowed(self) -> None:
        """The ``allowed_fn`` given at construction changed: forget its cached results."""
        ...

    def evaluations(self, command: Key, state: Key) -> np.ndarray:
        """A copy of ``Q^c[s, :]`` over all actions (``q_init`` if unvisited)."""
        ...

    def visits(self, command: Key, state: Key) -> int:
        """The exploration index of (command, state)."""
        ...

    def visited_states(self, command: Key) -> list:
        """The states with a row in ``Q^c``, in order of first visit."""
        ...

    def track_learned(self) -> None:
        """Start logging what is learned, for :meth:`export_learned` (sharing on;
        off by default, so a learner that shares nothing does no extra work)."""
        ...

    def export_learned(self) -> list:
        """What was learned since the last export, as plain data: per (command, state)
        updated, each updated action's evaluation and update count, and its value and
        count before those updates (:mod:`services.abm.sharing`); the log starts afresh."""
        ...

    def check_learned(self, rows: list) -> None:
        """ValueError if ``rows`` (a peer's export) is not a delta this learner can merge."""
        ...

    def merge_learned(self, exports: list, own: int) -> None:
        """Merge a group's exports of one exchange into the tables, each pair pooled as
        by one learner that made all the group's updates, without counting anything twice
        (the exploration index stays the learner's own)
        (:func:`services.abm.sharing.pool_row`): one export per robot in an order fixed
        for the run, ``own`` the index of this learner's."""
        ...

    def state_dict(self) -> dict:
        """Everything learned, the parameters and the RNG state, as msgpack-able
        plain data; restoring it continues exactly."""
        ...

    def load_state_dict(self, d: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict` output (refused if saved with other parameters)."""
        ...


__all__ = ["Learner", "Outcome"]
