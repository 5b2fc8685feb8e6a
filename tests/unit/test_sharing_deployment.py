"""[sharing] and join_phase in deployment files, and a newcomer in one process: it holds
until it joins and starts from the table its peer learned (deploy/run/inproc.py)."""
import tomllib
from pathlib import Path

import numpy as np
import pytest

from dacs_bus.checkpoint import load_checkpoint
from deploy.bench.collective import collective, learned_ticks, load_runs, plot_learning
from deploy.run.deployment import DeploymentError, load_deployment
from deploy.run.inproc import run_inproc
from services.abm.hybrid import HybridLearner, HybridParams

SHIPPED = Path(__file__).resolve().parents[2] / "deploy" / "collective_shared.toml"


def write(tmp_path, text: str) -> Path:
    p = tmp_path / "d.toml"
    p.write_text(text)
    return p


BASE = """
[run]
name = "s"
[[phases]]
name = "a"
ticks = 10
[[phases]]
name = "b"
ticks = 10
[[robots]]
name = "r0"
[[robots.levels]]
name = "locomotion"
plugin = "locomotion"
[[robots]]
name = "r1"
levels_from = "r0"
"""


def test_the_shipped_deployment_shares_locomotion_among_four_robots():
    dep = load_deployment(SHIPPED)
    assert dep.sharing.levels == ["locomotion"] and dep.sharing.every == 50
    assert dep.share_plan("r2", "locomotion") == (50, ["r0", "r1", "r3"])
    assert dep.share_plan("r2", "gait") is None
    assert tomllib.loads(SHIPPED.read_text())["run"]["name"] == "collective_shared"


@pytest.mark.parametrize("extra, field, expected", [
    ('[sharing]\nlevels = ["gait"]\n', "sharing.levels", "at least two robots"),
    ('[sharing]\nlevels = []\n', "sharing.levels", "non-empty"),
    ('[sharing]\nlevels = ["locomotion"]\nevery = 0\n', "sharing.every", "1..500"),
    ('[sharing]\nlevels = ["locomotion"]\nhow = 1\n', "sharing.how", "unknown field"),
])
def test_a_bad_sharing_table_names_the_file_and_the_field(tmp_path, extra, field, expected):
    p = write(tmp_path, BASE + extra)
    with pytest.raises(DeploymentError, match=expected) as e:
        load_deployment(p)
    assert str(p) in str(e.value) and f"'{field}'" in str(e.value)


def test_a_fixed_level_cannot_share(tmp_path):
    text = BASE.replace('plugin = "locomotion"\n', 'plugin = "locomotion"\n[[robots.levels]]\nname = "gait"\n'
                        'plugin = "gait"\n')
    p = write(tmp_path, text + '[sharing]\nlevels = ["gait"]\n')
    with pytest.raises(DeploymentError, match="adaptive levels"):
        load_deployment(p)


def test_join_phase_is_a_phase_of_the_deployment(tmp_path):
    dep = load_deployment(write(tmp_path, BASE.replace('levels_from = "r0"', 'levels_from = "r0"\njoin_phase = 1')))
    assert dep.start_tick("r1") == 10 and dep.start_tick("r0") == 0
    with pytest.raises(DeploymentError, match="robots\\[1\\].join_phase.*0..1"):
        load_deployment(write(tmp_path, BASE.replace('levels_from = "r0"', 'levels_from = "r0"\njoin_phase = 2')))


def tables(path: Path) -> dict:
    state, _ = load_checkpoint(path)
    learner = HybridLearner(HybridParams(), n_actions=625, seed=0)
    learner.load_state_dict(state["plugin"]["abm"]["learner"], strict=False)
    # the states updated (a row the learner only acted in holds nothing learned)
    return {c: {s: (learner.evaluations(c, s), learner.tried(c, s), learner.visits(c, s))
                for s in learner.visited_states(c) if learner.tried(c, s).any()} for c in learner.commands()}


def test_a_newcomer_holds_until_it_joins_and_starts_from_what_its_peer_learned(tmp_path):
    dep = collective(2, seed=3, ticks=30, every=10, join=40)
    run_inproc(dep, tmp_path)
    rows = (tmp_path / "trace" / "r1.locomotion.csv").read_text().splitlines()
    assert int(rows[1].split(",")[0]) == 40  # its first row is its first tick
    assert int((tmp_path / "trace" / "r0.locomotion.csv").read_text().splitlines()[1].split(",")[0]) == 0
    # at the join (the end of phase 0, after the exchange of tick 39) its evaluations and
    # update counts are its peer's; its exploration index is its own: nothing explored yet
    peer, new = (tables(tmp_path / "checkpoints" / f"{r}.locomotion.phase0.ckpt") for r in ("r0", "r1"))
    assert peer.keys() == new.keys() and sum(len(v) for v in peer.values()) > 10
    for c in peer:
        assert peer[c].keys() == new[c].keys()
        for s, (q, k, n) in peer[c].items():
            q2, k2, n2 = new[c][s]
            assert np.array_equal(q, q2) and np.array_equal(k, k2) and n2 == 0 < n, (c, s)


def test_the_bench_measures_every_run_against_what_a_lone_robot_typically_ends_at(tmp_path):
    ticks = [10 * i for i in range(100)]

    def run(kind, name, forward, left):
        return {"kind": kind, "seed": 1, "series": {name: {"forward": [ticks, forward], "left": [ticks, left]}}}

    late = [30.0] * 60 + [6.0] * 40
    runs = [run("alone", "r0", [30.0] * 40 + [4.0] * 60, [4.0] * 100), run("alone", "r1", late, late),
            run("alone", "r2", late, [4.0] * 100), run("shared", "r0", [30.0] * 10 + [4.5] * 90, [5.0] * 100),
            run("shared", "r1", [9.0] * 100, [9.0] * 100)]
    got = learned_ticks(runs)
    assert got["levels"] == {"1": 5.0}  # the median of the lone robots' 4, 6 and 5 over the two gaits
    # at most 5.5 to the end: r0 alone once its forward window holds two 30s ((6.6 + 4) / 2 = 5.3),
    # r2 once its holds none ((6 + 4) / 2), shared r0 once it holds one ((5.775 + 5) / 2);
    # r1 alone ends at 6 and shared r1 at 9: never
    assert got["per_run"] == [{"r0": ticks[57]}, {"r1": None}, {"r2": ticks[79]}, {"r0": ticks[28]}, {"r1": None}]
    for r in runs:
        r["extra"] = 4
    plot_learning(runs, got["levels"], tmp_path / "curves.png")
    assert (tmp_path / "curves.png").read_bytes()[:4] == b"\x89PNG"


def test_kept_runs_are_checked_and_pooled(tmp_path):
    a, b, bad = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "bad.json"
    a.write_text('[{"kind": "alone", "seed": 1, "extra": "r0", "series": {}}]')
    b.write_text('[{"kind": "alone", "seed": 2, "extra": "r0", "series": {}}]')
    bad.write_text('{"kind": "alone"}')
    assert [r["seed"] for r in load_runs([str(a), str(b)])] == [1, 2]
    with pytest.raises(DeploymentError, match="a run twice"):
        load_runs([str(a), str(a)])
    with pytest.raises(DeploymentError, match="bad.json: expected a runs.json"):
        load_runs([str(bad)])
    bad.write_text('[{"kind": "shared", "seed": 3, "extra": 4, "series": {}}]')
    with pytest.raises(DeploymentError, match=r"no lone robots' runs for seed\(s\) \[3\]"):
        load_runs([str(a), str(bad)])
