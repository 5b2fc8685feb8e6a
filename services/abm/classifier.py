"""State classification of an ABM (paper Sec. II, Fig. 3; Eq. 2).

The paper assumes an "idealized neural classification" with the macroscopic
behaviour of ART2-A. Two classifiers, selectable by name with
:func:`make_classifier`:

- ``"ideal"`` — :class:`IdealClassifier`: the quantized sensor vector itself is
  the class (a tuple of ints), i.e. the state of Eq. 2.
- ``"art2a"`` — :class:`ART2A` (Carpenter, Grossberg & Rosen 1991): returns a
  category index (int).

Both are callables ``classifier(x) -> state key`` with ``state_dict()`` /
``load_state_dict()``.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class IdealClassifier:
    """The quantized sensor vector is the class: ``x -> tuple(int(x_i))``."""

    name = "ideal"

    def __call__(self, x: Sequence[float]) -> tuple[int, ...]:
        out = []
        for v in np.asarray(x).ravel().tolist():
            iv = int(round(v))
            if iv != v:
                raise ValueError(f"IdealClassifier needs quantized (integer) sensors, got {v!r}")
            out.append(iv)
        return tuple(out)

    classify = __call__

    def config(self) -> dict:
        return {"name": self.name}

    def state_dict(self) -> dict:
        return {"name": self.name}

    def load_state_dict(self, d: dict) -> None:
        if d.get("name") != self.name:
            raise ValueError(f"not an {self.name} classifier state: {d.get('name')!r}")


def _normalize(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0.0 else v


class ART2A:
    """ART 2-A (Carpenter, Grossberg & Rosen 1991), fast commit / slow recode.

    1. Preprocessing. Optional complement coding (default): the input is scaled
       to ``[0, 1]`` by ``(x - lo) / (hi - lo)`` and ``1 - x'`` is appended (ART2-A's
       contrast enhancement discards non-positive components, so signed sensors
       such as the -1/0/+1 of Eqs. 13-14 would otherwise lose their sign). Then
       ``I = N(F0(N(x)))`` with ``N`` the L2 normalization and ``F0`` the
       contrast enhancement ``x_i if x_i > theta else 0`` (default
       ``theta = 1/sqrt(M)``, ``M`` the input dimension).
    2. Choice: ``T_j = I . w_j`` for committed categories, ``alpha * sum(I)`` for
       an uncommitted one (default ``alpha = 1/sqrt(M)``); ``J = argmax T_j``.
    3. Vigilance: if ``J`` is committed and ``T_J >= rho`` the input resonates
       with ``J``; otherwise a new category is committed with ``w = I`` (fast
       commit; ``T_J`` is the largest match, so no other category could pass).
    4. Slow recode on resonance: ``w_J = N(beta * N(psi) + (1 - beta) * w_J)``,
       ``psi_i = I_i if w_Ji > theta else 0``.

    ``max_categories`` (optional) caps the number of categories: beyond it an
    input joins its best match. ``classify(x, learn=False)`` only looks (and
    returns -1 where it would have committed a new category).
    """

    name = "art2a"

    def __init__(self, rho: float = 0.95, beta: float = 0.1, theta: float | None = None,
                 alpha: float | None = None, complement: bool = True,
                 lo: float = -1.0, hi: float = 1.0, max_categories: int | None = None):
        if not 0.0 <= rho <= 1.0:
            raise ValueError("vigilance rho must be in [0, 1]")
        if not 0.0 <= beta <= 1.0:
            raise ValueError("learning rate beta must be in [0, 1]")
        if complement and not hi > lo:
            raise ValueError("need hi > lo")
        self.rho, self.beta = float(rho), float(beta)
        self.theta = None if theta is None else float(theta)
        self.alpha = None if alpha is None else float(alpha)
        self.complement, self.lo, self.hi = bool(complement), float(lo), float(hi)
        if max_categories is not None and max_categories < 1:
            raise ValueError("max_categories must be >= 1")
        self.max_categories = None if max_categories is None else int(max_categories)
        self.dim: int | None = None           # M, the preprocessed dimension
        self.weights = np.zeros((0, 0))       # (n_categories, M), unit rows
        self.counts = np.zeros(0, dtype=np.int64)

    @property
    def n_categories(self) -> int:
        return self.weights.shape[0]

    def _theta(self) -> float:
        return 1.0 / np.sqrt(self.dim) if self.theta is None else self.theta

    def _alpha(self) -> float:
        return 1.0 / np.sqrt(self.dim) if self.alpha is None else self.alpha

    def preprocess(self, x: Sequence[float]) -> np.ndarray:
        """``I = N(F0(N(x')))``, ``x'`` the (complement coded) input."""
        v = np.asarray(x, dtype=np.float64).ravel()
        if self.complement:
            v = np.clip((v - self.lo) / (self.hi - self.lo), 0.0, 1.0)
            v = np.concatenate([v, 1.0 - v])
        if self.dim is None:
            self.dim = v.size
            self.weights = np.zeros((0, self.dim))
        elif v.size != self.dim:
            raise ValueError(f"input dimension {v.size} != {self.dim}")
        v = _normalize(v)
        v = np.where(v > self._theta(), v, 0.0)
        return _normalize(v)

    def match(self, x: Sequence[float]) -> np.ndarray:
        """Choice values ``T_j = I . w_j`` of the committed categories."""
        i = self.preprocess(x)
        return self.weights @ i

    def classify(self, x: Sequence[float], learn: bool = True) -> int:
        i = self.preprocess(x)
        if self.n_categories:
            t = self.weights @ i
            j = int(np.argmax(t))
            committed_wins = t[j] >= self._alpha() * float(i.sum())
            capped = self.max_categories is not None and self.n_categories >= self.max_categories
            if (committed_wins and t[j] >= self.rho) or capped:      # resonance
                if learn and self.beta > 0.0:
                    w = self.weights[j]
                    psi = np.where(w > self._theta(), i, 0.0)
                    self.weights[j] = _normalize(self.beta * _normalize(psi) + (1.0 - self.beta) * w)
                if learn:
                    self.counts[j] += 1
                return j
        if not learn:
            return -1
        self.weights = np.vstack([self.weights, i[None, :]])          # fast commit
        self.counts = np.append(self.counts, 1)
        return self.n_categories - 1

    __call__ = classify

    def config(self) -> dict:
        return {"name": self.name, "rho": self.rho, "beta": self.beta, "theta": self.theta,
                "alpha": self.alpha, "complement": self.complement, "lo": self.lo,
                "hi": self.hi, "max_categories": self.max_categories}

    def state_dict(self) -> dict:
        return {**self.config(), "dim": self.dim,
                "weights": self.weights.astype("<f8").tobytes(),
                "counts": self.counts.astype("<i8").tobytes()}

    def load_state_dict(self, d: dict) -> None:
        if d.get("name") != self.name:
            raise ValueError(f"not an {self.name} classifier state: {d.get('name')!r}")
        self.__init__(**{k: d[k] for k in self.config() if k != "name"})
        self.dim = None if d["dim"] is None else int(d["dim"])
        if self.dim is not None:
            w = np.frombuffer(d["weights"], dtype="<f8").astype(np.float64)
            self.weights = w.reshape(-1, self.dim)
            self.counts = np.frombuffer(d["counts"], dtype="<i8").astype(np.int64)

    @classmethod
    def from_state_dict(cls, d: dict) -> "ART2A":
        c = cls()
        c.load_state_dict(d)
        return c


CLASSIFIERS = {"ideal": IdealClassifier, "art2a": ART2A}


def make_classifier(name: str = "ideal", **params):
    """``"ideal"`` or ``"art2a"`` (with :class:`ART2A` parameters)."""
    try:
        cls = CLASSIFIERS[name]
    except KeyError:
        raise ValueError(f"unknown classifier {name!r}; choose one of {sorted(CLASSIFIERS)}") from None
    return cls(**params)


def classifier_from_state_dict(d: dict):
    c = make_classifier(d["name"])
    c.load_state_dict(d)
    return c
