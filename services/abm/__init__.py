"""The learning library of DACS's Adaptive Behaviour Modules (ABMs); pure, no I/O
(checkpoint files are ``dacs_bus.checkpoint``). Equation numbers refer to Digney & Gupta 1993
(docs/paper.md).

- :mod:`.abm` — :class:`ABM`, the module of the paper's Fig. 3 (classifier, one
  evaluation function per command, Eq. 1, the semi-Markov TD rule of its own
  transitions, checkpoint, policy), :class:`ABMParams`; :mod:`.level` —
  :class:`AdaptiveLevel`, a level plugin built on one ABM.
- :mod:`.costs` — cost per performed step and the convergence criterion.
- :mod:`.protocol` — :class:`Learner`, what an ABM calls on its learner (``act``,
  ``greedy``, ``update`` with :class:`Outcome` s, ``readapt``, ...).
- :mod:`.learners` — the registry :data:`LEARNERS` by ``learner_kind``,
  :func:`learner_params` (a ``learner`` table parsed), :func:`make_learner`.
- :mod:`.reinforcement` — Eq. 1 total reinforcement ``r_t = a_e r_e + a_g r_g + a_s r_s``
  (:class:`ReinforcementWeights`, :func:`total_reinforcement`), Eq. 15 ``r_g``.
- :mod:`.exploration` — the exploration term zeta of Eq. 3: a random bonus that
  decays in the adaptation count.
- :mod:`.learner` — :class:`TDLearner` (options :class:`TDParams`): per-command
  ``Q^c[s,u]`` (Eq. 9), action choice (Eq. 3), TD error and LMS update
  (Eqs. 4-8), the paper's rule, optionally with eligibility traces; exact ``state_dict``
  round trip.
- :mod:`.classifier` — state classification (Eq. 2): :class:`IdealClassifier`,
  :class:`ART2A`; :func:`make_classifier`.
- :mod:`.actions` — joint leg actions (Eqs. 11-12): :func:`encode_action`,
  :func:`decode_action` (leg0 = least significant base-5 digit).
- :mod:`.hybrid` — :class:`HybridLearner` (options :class:`HybridParams`): the
  joint table of Eqs. 3-8 for tried pairs, a learned per-leg factored estimate
  for untried ones, decaying step size.
- :mod:`.toy` — :class:`RingTask`, a cyclic-goal toy for tests and comparisons.
- :mod:`.statekeys` — state/command keys and their msgpack form.
- :mod:`.calibration` — :class:`ShapingCalibration`, the weight of a distance potential at
  which walking straight to the goal costs nothing net (the navigation ABM's shaping).
"""
from .actions import N_ACTIONS, decode_action, encode_action
from .classifier import ART2A, IdealClassifier, make_classifier
from .exploration import ExplorationParams, RandomBonus
from .hybrid import HybridLearner, HybridParams
from .learner import TDLearner, TDParams
from .learners import LEARNERS, learner_params, make_learner
from .protocol import Learner, Outcome
from .reinforcement import ReinforcementWeights, goal_reinforcement, total_reinforcement

__all__ = [
    "N_ACTIONS", "decode_action", "encode_action", "HybridLearner", "HybridParams", "ART2A", "IdealClassifier",
    "make_classifier", "ExplorationParams", "RandomBonus", "TDLearner", "TDParams", "LEARNERS", "Learner", "Outcome",
    "learner_params", "make_learner", "ReinforcementWeights", "goal_reinforcement", "total_reinforcement",
]
