"""``dacs bench baselines``: Stable-Baselines3 PPO and DQN against the locomotion ABM
on the forward gait, in the same world and seed.

The task: ``dacs/Locomotion-v0`` with ``command="forward"`` (``deploy/envs``):
the quadruped of ``deploy/paper.toml``'s world, action one of hold, v_ex,
v_rt, h_ex, h_rt per leg, reward the paper's r_t (Eq. 1, under the gait
drive's judgement), observation the quantized readings. DQN needs a
``Discrete`` action space: it sees ``Discrete(625)``, the ABM's own joint
action code (:class:`deploy.baselines.wrappers.FlatActions`); PPO sees the
``MultiDiscrete([5, 5, 5, 5])`` as it is. Both run with SB3's default
hyperparameters (``MlpPolicy``), on the CPU, one torch thread, seeded.
Uniformly random leg commands in the same environment are the reference
(``random``: what a learner gets before it has learned anything).

The ABM: ``deploy/paper.toml``'s intact phase, in-process, with the gait
drive commanding forward only (``gait.order = ["forward"]``), for as many
ticks as the baselines' budget and the same seed; its convergence tick and
converged (final) cost per performed step are ``deploy.reports.analysis``'s.

The measure (:mod:`deploy.baselines.measure`): a baseline's cost per
performed step while it learns, from the environment's ``info``; the first
tick at which its mean over the last 20 steps is within 10% of the ABM's
converged cost (or below it), else null, and the best such mean it reached
within ``--ticks``. ``docs/baselines.md`` says what this shows and what not.

Needs the optional extra: ``pip install -e '.[baselines]'``.
"""
from __future__ import annotations

import contextlib
import sys
import tempfile
import time
from pathlib import Path

from deploy.run.deployment import DeploymentError, load_deployment

PAPER = Path(__file__).resolve().parents[1] / "paper.toml"
ALGOS = ("ppo", "dqn")
COMMAND = "forward"
EXTRA = "pip install -e '.[baselines]'"


class MissingExtra(DeploymentError):
    """The optional ``baselines`` extra (stable-baselines3, torch) is not installed."""


def require_extra():
    """The SB3 module, or a :class:`MissingExtra` that says how to install it."""
    try:
        import stable_baselines3
        import torch  # noqa: F401
    except ImportError as e:
        raise MissingExtra(f"dacs bench baselines needs Stable-Baselines3 and torch, which are not installed "
                           f"({e.name or e}): {EXTRA}") from None
    return stable_baselines3


def _log(msg: str) -> None:
    print(f"bench baselines: {msg}", file=sys.stderr, flush=True)


def abm_deployment(ticks: int, seed: int):
    """paper.toml's intact phase, the drive commanding forward only, ``ticks`` long."""
    dep = load_deployment(PAPER).with_overrides(sets=[f'gait.order=["{COMMAND}"]'])
    dep.phases = dep.phases[:1]
    return dep.with_overrides(seed=seed, ticks=ticks)


def run_abm(ticks: int, seed: int, progress: bool = True) -> dict:
    """The ABM's forward gait: ticks to converge (from the run's start) and converged cost."""
    from deploy.reports.analysis import analyse, read_trace
    from deploy.run.inproc import run_inproc

    dep = abm_deployment(ticks, seed)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "abm"
        with contextlib.redirect_stdout(sys.stderr):  # its progress line; stdout's last line stays the JSON
            r = run_inproc(dep, out, progress=progress)
        rows = read_trace(out / "trace" / f"{dep.robots[0].name}.locomotion.csv")
        g = analyse(dep, out, rows=rows)["phases"][dep.phases[0].name]["gaits"][COMMAND]
    judged = [-float(x["r_t"]) for x in rows if int(x["judged"]) >= 0]  # the trace's r_t, Eq. 1 unshaped
    return {"ticks_to_converge": g["converged_at_tick"], "cost": g["final_cost_per_step"], "steps": g["steps"],
            "mean_cost_per_tick": _r(sum(judged) / len(judged)) if judged else None,
            "late_progress_per_100_ticks": g.get("late_progress_per_100_ticks"),
            "ticks_per_s": round(ticks / r["wall_s"], 1) if r["wall_s"] else None}


def make_env(seed: int):
    """The forward-gait environment (the quantized readings)."""
    import gymnasium as gym

    import deploy.envs  # noqa: F401  (registers dacs/Locomotion-v0)

    return gym.make("dacs/Locomotion-v0", command=COMMAND)


def run_baseline(algo: str, ticks: int, seed: int, target: float | None, progress: bool = True) -> dict:
    """One learner (``ppo``, ``dqn``, or ``random``: uniform random leg commands, the
    reference) for ``ticks`` ticks on the forward gait; its figures against ``target``."""
    from deploy.baselines.wrappers import FlatActions, StepCostMonitor

    t0 = time.monotonic()

    def report(mon: StepCostMonitor) -> None:
        rec = mon.costs.recent()
        el = time.monotonic() - t0
        _log(f"{algo} tick {mon.ticks}/{mon.budget} | {mon.ticks / el:.0f} ticks/s | steps {len(mon.costs.costs)} | "
             f"cost per step (last 20) {'-' if rec is None else f'{rec:.1f}'} | "
             f"ABM {'-' if target is None else f'{target:.1f}'}")

    mon = StepCostMonitor(make_env(seed), ticks, report if progress else None,
                          report_every=max(1, min(2000, ticks // 10)))
    if algo == "random":
        mon.action_space.seed(seed)
        mon.reset(seed=seed)
        while mon.ticks < ticks:
            _, _, terminated, truncated, _ = mon.step(mon.action_space.sample())
            if terminated or truncated:
                mon.reset()
    else:
        sb3 = require_extra()
        import torch

        torch.set_num_threads(1)  # small networks; a seed then fixes the run on the CPU
        env = FlatActions(mon) if algo == "dqn" else mon
        cls = {"ppo": sb3.PPO, "dqn": sb3.DQN}[algo]
        cls("MlpPolicy", env, seed=seed, device="cpu", verbose=0).learn(total_timesteps=ticks)
    mon.close()
    c = mon.costs
    best, best_tick = c.best()
    return {"ticks_to_within_10pct": c.ticks_to_within(target), "best_cost": _r(best), "best_cost_at_tick": best_tick,
            "final_cost": _r(c.final()), "steps": len(c.costs), "converged_at_tick": c.converged_at(),
            "mean_cost_per_tick": _r(mon.cost / mon.ticks) if mon.ticks else None,
            "ticks_run": mon.stepped, "episodes": mon.episodes,
            "ticks_per_s": round(mon.stepped / (time.monotonic() - t0), 1)}


def _r(x: float | None) -> float | None:
    return None if x is None else round(x, 3)


def bench_baselines(ticks: int = 20_000, seed: int = 1, algos: tuple[str, ...] = ALGOS,
                    progress: bool = True) -> dict:
    if ticks < 1:
        raise DeploymentError(f"--ticks {ticks}: expected a positive number of ticks")
    stable_baselines3 = require_extra()  # before the ABM's minutes, not after
    import torch

    _log(f"ABM: {PAPER.name}'s intact phase, forward only, {ticks} ticks, seed {seed}")
    abm = run_abm(ticks, seed, progress)
    _log(f"ABM: converged at tick {abm['ticks_to_converge']}, cost per step {abm['cost']} ({abm['steps']} steps)")
    # the baselines' target: the ABM's converged cost (none if it did not converge within the budget)
    target = abm["cost"] if abm["ticks_to_converge"] is not None else None
    out = {"command": COMMAND, "seed": seed, "budget_ticks": ticks, "window_steps": 20, "tolerance": 0.1,
           "abm_ticks_to_converge": abm["ticks_to_converge"], "abm_cost": target, "abm": abm,
           "hyperparameters": "stable-baselines3 defaults, MlpPolicy",
           "versions": {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__}}
    for algo in algos:
        _log(f"{algo.upper()}: {ticks} ticks, seed {seed}")
        r = run_baseline(algo, ticks, seed, target, progress)
        a, b = r["ticks_to_within_10pct"], abm["ticks_to_converge"]
        out.update({f"{algo}_ticks_to_within_10pct": a, f"{algo}_best_cost": r["best_cost"], algo: r,
                    f"{algo}_vs_abm_ticks_ratio": round(a / b, 2) if a is not None and b else None})
        if a is None and b:  # never within 10%: the ratio is above budget / ABM ticks
            out[f"{algo}_vs_abm_ticks_ratio_above"] = round(ticks / b, 2)
        _log(f"{algo.upper()}: within 10% of the ABM's cost at tick {a} (ABM converged at {b}, ratio "
             f"{out[f'{algo}_vs_abm_ticks_ratio']}); best {r['best_cost']} at tick {r['best_cost_at_tick']}, "
             f"final {r['final_cost']} ({r['steps']} steps)")
    _log(f"random leg commands (the reference): {ticks} ticks, seed {seed}")
    r = run_baseline("random", ticks, seed, target, progress)
    out.update({"random_best_cost": r["best_cost"], "random": r})
    _log(f"random: {r['steps']} steps, best {r['best_cost']}, mean cost per tick {r['mean_cost_per_tick']}")
    return out


def _run(a) -> dict:
    return bench_baselines(ticks=a.ticks, seed=a.seed)


def register(sub) -> None:
    from deploy.bench import add_bench

    sp = add_bench(sub, "baselines", "Stable-Baselines3 PPO and DQN against the locomotion ABM on the forward gait "
                                     f"(needs {EXTRA})", _run)
    sp.add_argument("--ticks", type=int, default=20_000, help="the budget of ticks of each learner and of the ABM (default 20,000)")
    sp.add_argument("--seed", type=int, default=1, help="the seed of the world, the ABM and the baselines")
