"""HybridLearner plus a learned model and planning (Dyna with full backups).

Same interface as :class:`services.abm.hybrid.HybridLearner`. The real
transitions are learned exactly as there (paper Eqs. 3-8 on the joint table,
factored prior for untried pairs). In addition the learner keeps a model and
after every ``plan_every``-th real transition (default 1; each mirror image
counts) makes ``plan_sweeps`` synchronous backups of the
same Eq. 4 target over every known state and allowed action:

* **tried pairs** (the joint table's entries): the empirical model of the pair
  per command c: the running mean ``R^c[s,u]`` of ``r_t``, the running mean
  ``A^c[s,u]`` of "achieved c" and the last next state ``w``; the backup
  ``Q^c[s,u] += eta_plan (R + gamma (1 - A) V^c(w) - Q^c[s,u])`` (Eqs. 4-8 on
  the model's expected transition; Eq. 6: no future after achieving c).
* **untried pairs**: a per-leg *posture model* predicts ``w``: each leg's
  (pos_v, pos_h) after its own option, learned from experience per leg as
  forgetting counts (``leg_forget``; a failed actuator shows up as a leg whose
  option no longer moves it). Immediate reward and achievement are factored
  per leg like the prior of :class:`HybridLearner`: ``r^c(s,u) = sum_leg
  g^c[s,leg,a_leg]`` and ``a^c(s,u) = clip(sum_leg h^c[s,leg,a_leg], 0, 1)``,
  each trained by LMS (step ``eta_model``) on every real transition out of s.
  Their score is ``r + gamma (1 - a) V^c(w_pred) + optimism``.

``V^c(w) = max_u S^c(w, u)`` over allowed u, as in Eq. 5. The posture model
needs states whose per-leg blocks are exactly (pos_v, pos_h), i.e. the
locomotion level's ``state_features = "posture"``; for other states
(``posture_block`` not 2) untried pairs keep the factored prior of
:class:`HybridLearner` and only tried pairs are planned on.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .hybrid import N_LEGS, N_OPTIONS, HybridLearner
from .statekeys import Key, key_from_wire, key_to_wire, norm_key

PLAN_FORMAT = "dacs.abm.PlanningLearner"


class _Model:
    """Per command, aligned with the command's joint rows."""

    __slots__ = ("rm", "am", "wl", "g", "h", "look", "pred", "allowed")

    def __init__(self):
        self.rm = np.zeros((0, N_OPTIONS ** N_LEGS))
        self.am = np.zeros((0, N_OPTIONS ** N_LEGS))
        self.wl = np.zeros((0, N_OPTIONS ** N_LEGS), dtype=np.int64)
        self.g = np.zeros((0, N_LEGS, N_OPTIONS))
        self.h = np.zeros((0, N_LEGS, N_OPTIONS))
        self.look = np.zeros((0, N_OPTIONS ** N_LEGS))
        self.pred: np.ndarray | None = None      # (n, k) predicted next rows for the allowed actions
        self.allowed: np.ndarray | None = None   # (n, k) allowed actions


class PlanningLearner(HybridLearner):
    """:class:`HybridLearner` + empirical / per-leg posture model + planning sweeps."""

    def __init__(self, n_actions: int = 625, *, plan_sweeps: int = 2, eta_plan: float = 1.0,
                 eta_model: float = 0.2, model_min_step: float = 0.1, leg_forget: float = 0.1,
                 optimism: float = 0.0, g_init: float = -2.0, posture_block: int = 2, plan_every: int = 1,
                 **kw: Any):
        super().__init__(n_actions, **kw)
        if plan_sweeps < 0 or not 0 < eta_plan <= 1 or not 0 < eta_model <= 1 or not 0 <= leg_forget < 1 \
                or not 0 < model_min_step <= 1:
            raise ValueError("bad planning parameters")
        self.plan_sweeps, self.eta_plan, self.eta_model = int(plan_sweeps), float(eta_plan), float(eta_model)
        self.model_min_step, self.leg_forget = float(model_min_step), float(leg_forget)
        self.optimism, self.g_init, self.posture_block = float(optimism), float(g_init), int(posture_block)
        self._models: dict[Key, _Model] = {}
        # per leg, (pos_v, pos_h, option) -> {(pos_v', pos_h'): weight}
        self._legs: list[dict[tuple, dict[tuple, float]]] = [{} for _ in range(N_LEGS)]
        self._dirty = True
        if plan_every < 1:
            raise ValueError("plan_every must be >= 1")
        self.plan_every, self._since_plan = int(plan_every), 0

    def config(self) -> dict:
        return {**super().config(), "plan_sweeps": self.plan_sweeps, "eta_plan": self.eta_plan,
                "eta_model": self.eta_model, "model_min_step": self.model_min_step,
                "leg_forget": self.leg_forget, "optimism": self.optimism, "g_init": self.g_init,
                "posture_block": self.posture_block, "plan_every": self.plan_every}

    # ---- model storage ---------------------------------------------------
    def _model(self, c: Key) -> _Model:
        m = self._models.get(c)
        if m is None:
            m = self._models[c] = _Model()
        n = len(self._table(c).states)
        k = m.rm.shape[0]
        if n > k:
            g = max(n - k, k, 8)
            A = self.n_actions
            m.rm = np.concatenate([m.rm, np.zeros((g, A))])
            m.am = np.concatenate([m.am, np.zeros((g, A))])
            m.wl = np.concatenate([m.wl, np.full((g, A), -1, dtype=np.int64)])
            m.g = np.concatenate([m.g, np.full((g, N_LEGS, N_OPTIONS), self.g_init / N_LEGS)])
            m.h = np.concatenate([m.h, np.zeros((g, N_LEGS, N_OPTIONS))])
            m.look = np.concatenate([m.look, np.full((g, A), np.nan)])
        return m

    def _scores(self, t, r, idx=None):
        u = np.arange(self.n_actions) if idx is None else idx
        j = t.qj[r, u]
        m = None
        for c, tt in self._tables.items():
            if tt is t:
                m = self._models.get(c)
                break
        f = self._fsum(t.qf[r], u)
        if m is not None and r < m.look.shape[0]:
            lk = m.look[r, u]
            f = np.where(np.isnan(lk), f, lk)
        return np.where(np.isnan(j), f, j)

    # ---- learning the model ----------------------------------------------
    def _posture(self, s: Key) -> list[tuple] | None:
        b = self.posture_block
        if b != 2 or not isinstance(s, tuple) or len(s) != 2 * N_LEGS:
            return None
        return [(s[2 * i], s[2 * i + 1]) for i in range(N_LEGS)]

    def _leg_observe(self, s: Key, u: int, w: Key) -> None:
        ps, pw = self._posture(s), self._posture(w)
        if ps is None or pw is None:
            return
        for leg in range(N_LEGS):
            key = (*ps[leg], int(self._digits[leg][u]))
            d = self._legs[leg].setdefault(key, {})
            before = max(d, key=d.get) if d else None
            for o in d:
                d[o] *= 1.0 - self.leg_forget
            d[pw[leg]] = d.get(pw[leg], 0.0) + 1.0
            if max(d, key=d.get) != before:
                self._dirty = True

    def _leg_predict(self, s: Key, u: int) -> Key | None:
        ps = self._posture(s)
        if ps is None:
            return None
        out = []
        for leg in range(N_LEGS):
            d = self._legs[leg].get((*ps[leg], int(self._digits[leg][u])))
            if not d:
                return None
            out.extend(max(d, key=d.get))
        return tuple(out)

    def _td(self, c, s, u, r_t, w, achieved, count, replayed=False):
        e = super()._td(c, s, u, r_t, w, achieved, count, replayed)
        if replayed:
            return e
        t = self._table(c)
        r, rw = t.row(s), t.row(w)
        m = self._model(c)
        k = int(t.kj[r, u])                 # already incremented
        step = max(self.model_min_step, 1.0 / k)
        m.rm[r, u] += step * (r_t - m.rm[r, u])
        m.am[r, u] += step * (float(achieved) - m.am[r, u])
        m.wl[r, u] = rw
        d = [self._digits[leg][u] for leg in range(N_LEGS)]
        eg = self.eta_model * (r_t - sum(m.g[r, leg, d[leg]] for leg in range(N_LEGS))) / N_LEGS
        eh = self.eta_model * (float(achieved) - sum(m.h[r, leg, d[leg]] for leg in range(N_LEGS))) / N_LEGS
        for leg in range(N_LEGS):
            m.g[r, leg, d[leg]] += eg
            m.h[r, leg, d[leg]] += eh
        return e

    def update_shared(self, s, u, w, r_e, r_s, achieved_by, r_g_by=None, commanded=None):
        self._leg_observe(norm_key(s), int(u), norm_key(w))
        errors = super().update_shared(s, u, w, r_e, r_s, achieved_by, r_g_by, commanded)
        self.plan()
        return errors

    def update_parts(self, command, s, u, w, r_e, r_s, r_g, goal_achieved):
        self._leg_observe(norm_key(s), int(u), norm_key(w))
        e = super().update_parts(command, s, u, w, r_e, r_s, r_g, goal_achieved)
        self.plan()
        return e

    # ---- planning --------------------------------------------------------
    def _leg_table(self) -> np.ndarray:
        """(leg, posture code 0..3, option) -> predicted posture code, -1 unknown;
        code = 2 * (pos_v > 0) + (pos_h > 0)."""
        T = np.full((N_LEGS, 4, N_OPTIONS), -1, dtype=np.int64)
        for leg, L in enumerate(self._legs):
            for (pv, ph, a), d in L.items():
                if d:
                    ov, oh = max(d, key=d.get)
                    T[leg, 2 * (pv > 0) + (ph > 0), a] = 2 * (ov > 0) + (oh > 0)
        return T

    def _refresh(self, c: Key) -> None:
        """Allowed actions and posture-model successors of every row (adds rows
        for predicted states, up to closure)."""
        t = self._table(c)
        T = self._leg_table() if self.posture_block == 2 else None
        i = 0
        allowed, pred = [], []
        while i < len(t.states):
            s = t.states[i]
            a = self._allowed(s)
            allowed.append(a)
            ps = self._posture(s) if T is not None else None
            if ps is None:
                pred.append(np.full(len(a), -1, dtype=np.int64))
            else:
                nxt = [T[leg, 2 * (ps[leg][0] > 0) + (ps[leg][1] > 0), self._digits[leg][a]] for leg in range(N_LEGS)]
                ok = np.all(np.stack(nxt) >= 0, axis=0)
                code = sum(nxt[leg] * 4 ** leg for leg in range(N_LEGS))
                rows = {}
                p = np.full(len(a), -1, dtype=np.int64)
                for j in np.flatnonzero(ok):
                    cd = int(code[j])
                    r = rows.get(cd)
                    if r is None:
                        w = tuple(x for leg in range(N_LEGS)
                                  for x in ((1 if (cd >> (2 * leg + 1)) & 1 else -1), (1 if (cd >> (2 * leg)) & 1 else -1)))
                        r = rows[cd] = t.row(w)
                    p[j] = r
                pred.append(p)
            i += 1
        m = self._model(c)
        k = max((len(a) for a in allowed), default=0)
        if any(len(a) != k for a in allowed):      # pad with the first allowed action
            pred = [np.concatenate([p, np.full(k - len(p), p[0])]) for p in pred]
            allowed = [np.concatenate([a, np.full(k - len(a), a[0])]) for a in allowed]
        m.allowed = np.array(allowed, dtype=np.int64).reshape(len(allowed), k)
        m.pred = np.array(pred, dtype=np.int64).reshape(len(pred), k)

    def plan(self) -> None:
        """``plan_sweeps`` backups over all rows, once every ``plan_every`` updates."""
        self._since_plan += 1
        if not self.plan_sweeps or self._since_plan < self.plan_every:
            return
        self._since_plan = 0
        refresh = self._dirty
        self._dirty = False
        for c in list(self._tables):
            t = self._table(c)
            m = self._model(c)
            if refresh or m.allowed is None or m.allowed.shape[0] != len(t.states):
                self._refresh(c)
                m = self._model(c)
            n = len(t.states)
            if n == 0:
                continue
            A, P = m.allowed, m.pred
            rows = np.arange(n)[:, None]
            tried = t.kj[rows, A] > 0
            R, Ach, W = m.rm[rows, A], m.am[rows, A], m.wl[rows, A]
            d = self._digits
            G = sum(m.g[rows, leg, d[leg][A]] for leg in range(N_LEGS))
            H = np.clip(sum(m.h[rows, leg, d[leg][A]] for leg in range(N_LEGS)), 0.0, 1.0)
            Q = t.qj[rows, A]
            qf = t.qf[:n]
            F = sum(qf[rows, leg, d[leg][A]] for leg in range(N_LEGS))
            S = np.where(tried, Q, F)
            V = S.max(axis=1)
            for _ in range(self.plan_sweeps):
                Vx = np.append(V, self.q_init)             # index -1: unknown successor
                Q = np.where(tried, Q + self.eta_plan * (R + self.gamma * (1.0 - Ach) * Vx[W] - Q), Q)
                U = np.where(P >= 0, G + self.gamma * (1.0 - H) * Vx[P] + self.optimism, F)
                S = np.where(tried, Q, U)
                V = S.max(axis=1)
            t.qj[rows, A] = np.where(tried, Q, t.qj[rows, A])
            m.look[rows, A] = np.where(tried, np.nan, U)

    # ---- persistence -----------------------------------------------------
    def state_dict(self) -> dict:
        d = super().state_dict()
        models = []
        for c, m in self._models.items():
            n = len(self._table(c).states)
            models.append({"command": key_to_wire(c), **{
                f: getattr(m, f)[:n].astype("<i8" if f == "wl" else "<f8").tobytes()
                for f in ("rm", "am", "wl", "g", "h", "look")}})
        legs = [[[list(k), [[list(o), wgt] for o, wgt in dd.items()]] for k, dd in L.items()] for L in self._legs]
        d["plan"] = {"format": PLAN_FORMAT, "models": models, "legs": legs, "since_plan": self._since_plan}
        return d

    def load_state_dict(self, d: Mapping[str, Any], strict: bool = True) -> None:
        d = {**d, "config": {"plan_every": 1, **d["config"]}}  # states saved before plan_every
        super().load_state_dict(d, strict)
        p = d["plan"]
        self._models = {}
        A = self.n_actions
        for md in p["models"]:
            c = key_from_wire(md["command"])
            m = self._model(c)
            n = len(self._table(c).states)
            for f, shape, dt in (("rm", (A,), "<f8"), ("am", (A,), "<f8"), ("wl", (A,), "<i8"),
                                 ("g", (N_LEGS, N_OPTIONS), "<f8"), ("h", (N_LEGS, N_OPTIONS), "<f8"),
                                 ("look", (A,), "<f8")):
                getattr(m, f)[:n] = np.frombuffer(md[f], dtype=dt).reshape((n, *shape))
        self._legs = [{tuple(k): {tuple(o): float(wgt) for o, wgt in dd} for k, dd in L} for L in p["legs"]]
        self._since_plan = int(p.get("since_plan", 0))
        self._dirty = True


__all__ = ["PlanningLearner"]
