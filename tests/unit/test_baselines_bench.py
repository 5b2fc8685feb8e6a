"""``dacs bench baselines`` for real, with a tiny budget (needs the baselines extra)."""
import json

import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def sb3():
    return pytest.importorskip("stable_baselines3", reason="the baselines extra is not installed: "
                                                           "pip install -e '.[baselines]'")


def test_bench_runs_both_baselines_beside_the_abm_and_a_seed_fixes_them(sb3, capsys):
    from deploy.bench.baselines import run_baseline
    from deploy.cli import main

    assert main(["bench", "baselines", "--json", "--ticks", "300", "--seed", "2"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out.strip().splitlines()[-1])
    assert out["budget_ticks"] == 300 and out["seed"] == 2
    for key in ("abm_ticks_to_converge", "abm_cost", "ppo_ticks_to_within_10pct", "ppo_best_cost",
                "ppo_vs_abm_ticks_ratio", "dqn_ticks_to_within_10pct", "dqn_best_cost", "dqn_vs_abm_ticks_ratio"):
        assert key in out
    assert out["abm"]["steps"] >= 0 and out["abm"]["ticks_per_s"] > 0
    assert "random_best_cost" in out
    for algo in ("ppo", "dqn", "random"):
        r = out[algo]
        assert r["ticks_run"] >= 300 and r["episodes"] >= 2      # 200-tick episodes
        assert r["mean_cost_per_tick"] >= 1.0                      # every tick costs at least R_low
    assert "ppo tick 300/300" in captured.err and "dqn tick 300/300" in captured.err   # the progress
    # the same seed, the same learner's run
    for algo in ("dqn", "random"):
        a, b = (run_baseline(algo, 300, 2, None, progress=False) for _ in range(2))
        for r in (a, b):
            r.pop("ticks_per_s")
        assert a == b
        assert a["mean_cost_per_tick"] == out[algo]["mean_cost_per_tick"]
