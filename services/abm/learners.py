"""The learners an ABM can use, by ``learner_kind``, and their parameters.

``learner_kind`` selects a learner class and its parameter dataclass
(:data:`LEARNERS`); a deployment's ``learner = {...}`` table is parsed into that
dataclass by :func:`learner_params` (errors prefixed ``learner.``), so a
deployment is checked on loading, before any learner is built.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from dacs_bus.params import parse, to_plain

from .hybrid import HybridLearner, HybridParams
from .learner import TDLearner, TDParams
from .protocol import Learner
from .statekeys import Key

LEARNERS: dict[str, tuple[type, type]] = {"td": (TDLearner, TDParams), "hybrid": (HybridLearner, HybridParams)}
"""``learner_kind`` -> (learner class, its parameter dataclass)."""


def learner_params(kind: str, params: Mapping | Any) -> TDParams:
    """``params`` (a table, or already the kind's parameter dataclass) as the
    parameters of learner ``kind``; ValueError naming the field."""
    try:
        pcls = LEARNERS[kind][1]
    except (KeyError, TypeError):
        raise ValueError(f"learner_kind: expected one of {sorted(LEARNERS)}, got {kind!r}") from None
    if type(params) is pcls:
        return params
    if dataclasses.is_dataclass(params):  # another kind's parameters: what this kind accepts of them
        params = to_plain(params)
    if not isinstance(params, Mapping):
        raise ValueError(f"learner: expected a table of {pcls.__name__}'s parameters, got {params!r}")
    return parse(pcls, params, prefix="learner.")


def make_learner(kind: str, params: Mapping | Any, *, n_actions: int, seed: int,
                 allowed_fn: Callable[[Key], Any] | None = None) -> Learner:
    """The learner ``kind`` (a key of :data:`LEARNERS`) with ``params`` (see :func:`learner_params`)."""
    params = learner_params(kind, params)
    return LEARNERS[kind][0](params, n_actions=n_actions, seed=seed, allowed_fn=allowed_fn)


__all__ = ["LEARNERS", "learner_params", "make_learner"]
