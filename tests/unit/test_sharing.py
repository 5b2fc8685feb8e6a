"""Sharing what robots learn (services/abm/sharing.py): the merge's arithmetic, no double
counting over exchanges, both learners, the faults rule, malformed deltas, checkpoints,
and the lockstep of an exchange (dacs_bus/stepper.py)."""
import numpy as np
import pytest

from dacs_bus.codec import Share, decode, encode
from dacs_bus.level_core import LevelCore
from dacs_bus.plugin import LevelOutputs, LevelPlugin
from dacs_bus.readings import Readings
from dacs_bus.stepper import Learned, LevelStepper, SharePlan, Stepped
from dacs_bus.codec import Sense
from services.abm.abm import ABM, ABMParams
from services.abm.hybrid import HybridLearner, HybridParams
from services.abm.learner import TDLearner, TDParams
from services.abm.protocol import Outcome
from services.abm.sharing import LearnedSince, RowDelta, pool_row, step_retention


def td(seed=0):
    L = TDLearner(TDParams(gamma=0.9, eta=0.5), n_actions=4, seed=seed)
    L.track_learned()
    return L


def hybrid(seed=0):
    L = HybridLearner(HybridParams(gamma=0.95, eta=0.5, eta_power=1.0, eta_min=0.1), n_actions=625, seed=seed)
    L.track_learned()
    return L


def learn_some(L, rng, n=60, states=4):
    for _ in range(n):
        s, w = int(rng.integers(states)), int(rng.integers(states))
        u = int(rng.integers(L.n_actions if L.n_actions < 10 else 7))
        L.update((s,), u, (w,), [Outcome(0, -float(rng.integers(1, 5)), bool(rng.integers(2))),
                                 Outcome(1, -1.0, False)])


def exchange(learners):
    exports = [L.export_learned() for L in learners]
    for i, L in enumerate(learners):
        L.merge_learned(exports, i)


def test_pool_row_from_scratch_weights_by_updates_and_adds_only_the_others_counts():
    # from an untouched base (K = 0, a first step of 1: nothing of the base is left),
    # the pool is federated averaging's: the values weighted by their updates
    a = RowDelta(0, (1,), counts={2: 3, 5: 1}, values={2: -4.0, 5: -1.0}, bases={2: -8.0, 5: -8.0},
                 before={2: 0, 5: 0}, updates=4, extra=[1.0, 2.0])
    b = RowDelta(0, (1,), counts={2: 1}, values={2: -8.0}, bases={2: -8.0}, before={2: 0},
                 updates=1, extra=[6.0, 7.0])
    p = pool_row([(True, a), (False, b)], step_retention(1.0, 0.0, 1.0))
    assert p.values == pytest.approx({2: (3 * -4.0 + 1 * -8.0) / 4, 5: -1.0}, abs=1e-12)
    assert p.values[5] == -1.0  # one robot's value is taken exactly
    assert p.added_counts == {2: 1}
    assert p.extra == [(4 * 1.0 + 6.0) / 5, (4 * 2.0 + 7.0) / 5]
    # a pair nobody updated is not in the result: it keeps its value
    assert pool_row([(True, RowDelta(0, (1,)))], step_retention(0.5)).values == {}


def test_step_retention_is_the_product_of_the_steps():
    for eta, eta_min, power in [(0.5, 0.1, 1.0), (0.5, 0.0, 1.0), (0.3, 0.05, 0.5), (0.5, 0.0, 0.0), (0.2, 0.4, 1.0)]:
        ret = step_retention(eta, eta_min, power)
        for K, k in [(0, 1), (0, 7), (3, 10), (40, 5)]:
            want = 1.0
            for i in range(K, K + k):
                want *= 1.0 - (max(eta_min, eta / (1.0 + i) ** power) if power else eta)
            assert ret(K, k) == pytest.approx(want, rel=1e-12), (eta, eta_min, power, K, k)


def one_pair_updates(L, targets):
    for t in targets:  # performed: Q_virtual = 0, the target is r_t (Eq. 6)
        L.update((0,), 3, (1,), [Outcome(0, t, True)])


@pytest.mark.parametrize("params", [dict(eta=1.0, eta_power=1.0, eta_min=0.0),   # the running mean
                                    dict(eta=0.5, eta_power=1.0, eta_min=0.1)])  # paper.toml's schedule
def test_pooling_is_one_learner_making_all_the_groups_updates(params):
    """Four robots each update one pair 10 times after a common history of 30 updates.
    After the exchange every robot holds what one learner making all 70 updates would:
    exactly the mean of every target with the running-mean step; with paper.toml's
    floor of 0.1, 0.9**40 of the base and the rest the mean of the robots' (exponentially
    weighted) means of their targets."""
    def make(seed):
        return HybridLearner(HybridParams(gamma=0.95, **params), n_actions=625, seed=seed)
    rng = np.random.default_rng(5)
    warm = rng.uniform(-9, -1, 30)
    targets = [rng.uniform(-3, -1, 10) + j for j in range(4)]
    group = [make(i) for i in range(4)]
    for L, ts in zip(group, targets):
        one_pair_updates(L, warm)
        L.track_learned()
        one_pair_updates(L, ts)
    exchange(group)
    got = {float(L.evaluations(0, (0,))[3]) for L in group}
    assert len(got) == 1 and int(group[0].tried(0, (0,))[3]) == 70
    got = got.pop()
    base = make(0)
    one_pair_updates(base, warm)
    base = float(base.evaluations(0, (0,))[3])
    new = np.concatenate(targets)
    if params["eta"] == 1.0:
        assert got == pytest.approx(np.mean(np.concatenate([warm, new])), abs=1e-9)
    else:
        w = 0.9 ** np.arange(9, -1, -1)  # the weight of each of a robot's 10 steps of 0.1
        ewmean = np.mean([np.dot(w, ts) / w.sum() for ts in targets])
        assert got == pytest.approx(0.9 ** 40 * base + (1 - 0.9 ** 40) * ewmean, abs=1e-9)
    # federated averaging (the mean of the four robots' values) keeps 0.9**10 of the base
    # with the floor, 30/40 with the running mean: one robot's progress, not four's
    fedavg = np.mean([float(L0.evaluations(0, (0,))[3]) for L0 in _learned(make, warm, targets)])
    assert abs(got - np.mean(new)) < abs(fedavg - np.mean(new))


def _learned(make, warm, targets):
    out = []
    for i, ts in enumerate(targets):
        L = make(i)
        one_pair_updates(L, warm)
        one_pair_updates(L, ts)
        out.append(L)
    return out


@pytest.mark.parametrize("make", [td, hybrid])
def test_exchanges_leave_identical_tables_and_honest_counts(make):
    rng = np.random.default_rng(1)
    group = [make(seed=i) for i in range(3)]
    updates = {}
    for _round in range(3):  # three exchanges: the counts must not count the shared history again
        for L in group:
            before = L.real_updates
            learn_some(L, rng)
            updates[id(L)] = updates.get(id(L), 0) + L.real_updates - before
        exchange(group)
    total = sum(updates.values())
    for c in (0, 1):
        states = sorted(set().union(*(L.visited_states(c) for L in group)))
        for s in states:
            q = [L.evaluations(c, s) for L in group]
            assert all(np.array_equal(q[0], x) for x in q[1:]), (c, s)
    # the exploration index stays each robot's own: its visits sum to the updates it made
    for L in group:
        assert sum(L.visits(c, s) for c in (0, 1) for s in L.visited_states(c)) == updates[id(L)]
    if make is hybrid:
        kj = sum(int(group[0].tried(c, s).sum()) for c in (0, 1) for s in group[0].visited_states(c))
        assert kj == total and all(np.array_equal(group[0].tried(0, s), group[2].tried(0, s))
                                   for s in group[0].visited_states(0))


def test_a_lone_learner_merging_only_itself_changes_nothing():
    rng = np.random.default_rng(2)
    L = hybrid()
    learn_some(L, rng)
    before = L.state_dict()
    L.merge_learned([L.export_learned()], 0)
    after = L.state_dict()
    for a, b in zip(before["tables"], after["tables"]):
        assert a == b


def test_malformed_delta_is_refused_before_anything_changes():
    rng = np.random.default_rng(3)
    a, b = td(0), td(1)
    learn_some(a, rng)
    learn_some(b, rng)
    own, theirs = a.export_learned(), b.export_learned()
    before = a.state_dict()["tables"]
    bad = [list(r) for r in theirs]
    bad[-1][3] = [float("nan")] * len(bad[-1][3])
    with pytest.raises(ValueError, match="finite"):
        a.merge_learned([own, bad], 0)
    with pytest.raises(ValueError, match="not in 0..3"):
        a.check_learned([[0, [1], [9], [-1.0], [1], [-8.0], [0], 1, []]])
    with pytest.raises(ValueError, match="expected"):
        a.check_learned([[0, [1], [1]]])
    assert a.state_dict()["tables"] == before


def test_the_log_since_the_last_exchange_is_in_the_checkpoint():
    rng = np.random.default_rng(4)
    a = hybrid()
    learn_some(a, rng)
    b = hybrid()
    b.load_state_dict(a.state_dict())
    assert b.export_learned() == a.export_learned() != []
    # a learner that does not share saves nothing of it (the main job's checkpoints unchanged)
    plain = HybridLearner(HybridParams(), n_actions=625, seed=0)
    assert "since" not in plain.state_dict()


def abm(seed):
    m = ABM(ABMParams(learner_kind="td", learner={"eta": 0.5}), n_commands=1, n_actions=3, seed=seed)
    m.share_enable()
    return m


def feed(m, faults, n, seed):
    rng = np.random.default_rng(seed)
    m.faults_changed(faults)
    for _ in range(n):
        s, u, w = (int(rng.integers(3)),), int(rng.integers(3)), (int(rng.integers(3)),)
        m.learner.update(s, u, w, [Outcome(0, -float(rng.integers(1, 4)), False)])


def test_only_evaluations_learned_under_the_same_faults_are_taken_in():
    intact, lame, alike = abm(0), abm(1), abm(2)
    feed(intact, [], 30, 0)
    feed(lame, [[0, "h"]], 30, 1)  # its faults changed: the (empty) intact log is sealed
    feed(alike, [[0, "h"]], 30, 2)
    ex = {k: m.share_export() for k, m in (("i", intact), ("l", lame), ("a", alike))}
    before = intact.learner.state_dict()["tables"]
    order = [ex["a"], ex["i"], ex["l"]]  # the run's order (by robot name)
    intact.share_merge(order, 1)
    assert intact.learner.state_dict()["tables"] == before  # nothing of the limping robots
    lame.share_merge(order, 2)
    alike.share_merge(order, 0)
    for s in lame.learner.visited_states(0):
        assert np.array_equal(lame.learner.evaluations(0, s), alike.learner.evaluations(0, s))


def test_what_was_learned_before_a_fault_is_shared_as_intact():
    a, b = abm(0), abm(1)
    feed(a, [], 20, 0)
    learned_intact = a.learner.visited_states(0)
    feed(a, [[3, "h"]], 0, 0)  # the fault comes before the exchange: the intact part is sealed
    segs = a.share_export()
    assert [s[0] for s in segs] == [[], [[3, "h"]]] and segs[0][1] and not segs[1][1]
    b.share_merge([segs, b.share_export()], 1)  # b is intact: it takes a's intact learning
    assert set(b.learner.visited_states(0)) == set(learned_intact)


# ---- the lockstep of an exchange ------------------------------------------------------

class Sharer(LevelPlugin):
    """A bottom level that shares a counter: what it exports and what it merged."""
    bottom = True
    adaptive = True

    def __init__(self, params=None, seed=0):
        super().__init__(params or {}, seed)
        self.merged, self.n = [], 0

    def step(self, inputs):
        self.n += 1
        return LevelOutputs(action=[0, 0, 0, 0], report=0.0)

    def learn(self, judgement):
        return {}

    def share_enable(self):
        pass

    def share_export(self):
        return [[[], [self.n]]]

    def share_check(self, segments):
        if not isinstance(segments, list):
            raise ValueError("bad share")

    def share_merge(self, exports, own):
        self.merged.append((exports, own))


def sense(t):
    return Sense(tick=t, robot="r1", phase=0, readings=Readings().to_wire())


def test_a_level_waits_for_its_peers_shares_merges_in_their_order_and_can_go_without():
    plugin = Sharer()
    st = LevelStepper(LevelCore(plugin, "r1", "loco", None), sharing=SharePlan(2, ("r2", "r0")))
    assert st.sharing.peers == ("r0", "r2")
    st.put(sense(0))
    assert isinstance(st.advance(), Stepped)
    ev = st.advance()
    assert isinstance(ev, Learned) and ev.share is None
    st.put(sense(1))
    st.advance()
    ev = st.advance()
    assert ev.share == Share(tick=1, robot="r1", segments=[[[], [2]]])
    assert decode(encode(ev.share)) == ev.share
    st.put(sense(2))
    assert st.missing() == [("share:r0", 1), ("share:r2", 1)] and st.advance() is None
    st.put(Share(tick=1, robot="r2", segments=[[[], ["two"]]]))
    assert st.advance() is None and st.missing() == [("share:r0", 1)]
    st.put(Share(tick=1, robot="r0", segments=[[[], ["zero"]]]))
    assert isinstance(st.advance(), Stepped)
    assert plugin.merged == [([[[[], ["zero"]]], [[[], [2]]], [[[], ["two"]]]], 1)]
    st.advance()
    # the next exchange: r0 is dead; the runner says to go on without it
    st.put(sense(3))
    st.advance()
    st.advance()
    st.put(sense(4))
    st.put(Share(tick=3, robot="r2", segments=[[[], ["two"]]]))
    assert st.missing() == [("share:r0", 3)]
    assert isinstance(st.advance(without_shares={"r0"}), Stepped)
    assert plugin.merged[-1] == ([[[[], [4]]], [[[], ["two"]]]], 0)
    # a malformed share is refused (the runner rejects it) and not waited for
    st.advance()
    st.put(sense(5))
    st.advance()
    st.advance()
    with pytest.raises(ValueError):
        st.put(Share(tick=5, robot="r0", segments={"bad": 1}))
    st.put(Share(tick=5, robot="r2", segments=[]))
    st.put(sense(6))
    assert isinstance(st.advance(), Stepped) and plugin.merged[-1] == ([[[[], [6]]], []], 0)
    # a share of another robot, or of no peer, is of no use here
    assert not st.put(Share(tick=7, robot="r9", segments=[]))


def test_a_level_that_joins_later_holds_and_learns_nothing_until_then():
    plugin = Sharer()
    st = LevelStepper(LevelCore(plugin, "r1", "loco", None), start_tick=2)
    for t in range(4):
        st.put(sense(t))
        ev = st.advance()
        assert ev.outputs.action == [0, 0, 0, 0]
        st.advance()
    assert plugin.n == 2  # stepped at ticks 2 and 3 only


def test_a_level_that_cannot_share_is_refused():
    class Fixed(LevelPlugin):
        bottom = True

        def step(self, inputs):
            return LevelOutputs(action=[0, 0, 0, 0])

    with pytest.raises(ValueError, match="cannot share"):
        LevelStepper(LevelCore(Fixed({}, 0), "r0", "x", None), sharing=SharePlan(5, ("r1",)))
