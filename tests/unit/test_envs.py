"""The Gymnasium environment dacs/Locomotion-v0 in one process (deploy/envs): the API
checker, the registration, seeding, and its rewards and performed steps against the
traces that `dacs run` writes for the same actions."""
from __future__ import annotations

import math
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import deploy.envs
from dacs_bus.readings import Pose, Readings
from deploy.reports.analysis import read_trace, steps_from_trace
from deploy.run.deployment import load_deployment
from deploy.envs import task as T
from deploy.envs.locomotion import LocomotionEnv
from deploy.run.inproc import run_inproc

REPO = T.PAPER.parents[1]


@pytest.mark.parametrize("obs", ["quantized", "raw"])
@pytest.mark.filterwarnings("ignore:.*A Box observation space m")  # raw forces have no bound: (-inf, inf)
def test_passes_gymnasiums_env_checker(obs):
    env = gymnasium.make("dacs/Locomotion-v0", obs=obs, render_mode="rgb_array")
    try:
        check_env(env.unwrapped)
        env.reset(seed=0)
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    finally:
        env.close()


def test_registered_with_the_drives_period_as_time_limit():
    env = gymnasium.make("dacs/Locomotion-v0", max_episode_steps=3)
    try:
        assert gymnasium.spec("dacs/Locomotion-v0").max_episode_steps == deploy.envs.EPISODE_TICKS == 200
        env.reset(seed=0)
        done = [env.step([0, 0, 0, 0])[3] for _ in range(3)]
        assert done == [False, False, True]  # truncated by the TimeLimit
    finally:
        env.close()


def test_made_by_module_path_without_importing_it_first():
    code = ("import gymnasium; e = gymnasium.make('deploy.envs:dacs/Locomotion-v0', command='left'); "
            "o, i = e.reset(seed=0); print(i['command'], o.shape)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[-2:] == ["left", "(18,)"]


def _rollout(env, seed, n, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    rng = np.random.default_rng(seed)
    out = [obs.tolist()]
    for _ in range(n):
        o, r, term, trunc, info = env.step(rng.integers(0, 5, 4))
        out.append((o.tolist(), r, term, trunc, info))
    return out


def test_same_seed_same_trajectory_and_the_command_matters():
    a, b = LocomotionEnv(obs="raw"), LocomotionEnv(obs="raw")
    try:
        first = _rollout(a, 7, 40)
        assert _rollout(b, 7, 40) == first            # another environment
        assert _rollout(a, 7, 40) == first            # the same one, after an episode
        left = _rollout(a, 7, 40, options={"command": "left"})
        assert [x[0] for x in left[1:]][:3] != [x[0] for x in first[1:]][:3]  # the command is observed
        assert left[1][4]["command"] == "left" and first[1][4]["command"] == "forward"
        assert _rollout(a, 7, 1)[1][4]["command"] == "forward"  # an option holds for its episode only
    finally:
        a.close()
        b.close()


def _trace_run(file, tmp_path, ticks, world=None):
    dep = load_deployment(REPO / file)
    dep.phases = dep.phases[:1]
    dep = dep.with_overrides(ticks=ticks, world_file=world)
    run_inproc(dep, tmp_path)
    return read_trace(tmp_path / "trace" / "r0.locomotion.csv")


def _replay(env, rows):
    """The trace's actions replayed from the start: per tick t >= 1 the step into it."""
    obs, _ = env.reset(seed=0)
    out = [(obs, None, None)]
    for prev in rows[:-1]:
        o, r, _, _, info = env.step([int(x) for x in prev["action"].split()])
        out.append((o, r, info))
    return out


def test_rewards_are_the_locomotion_levels_r_t_in_the_paper_run(tmp_path):
    rows = _trace_run("deploy/paper.toml", tmp_path, 40)   # the ABM learning, tick by tick
    env = LocomotionEnv()
    try:
        got = _replay(env, rows)
    finally:
        env.close()
    for row, (obs, r, info) in zip(rows, got):
        pos_q = [2 * int(x) - 1 for x in obs[8:16]]           # the ABM's posture state
        assert pos_q == [int(x) for x in row["state"].split()], row["tick"]
        if r is not None:
            assert r == pytest.approx(float(row["r_t"]), abs=1e-9), row["tick"]
            assert (info["r_e"], info["r_g"], info["r_s"]) == pytest.approx(
                (float(row["r_e"]), float(row["r_g"]), float(row["r_s"])), abs=1e-9)
            assert info["cost"] == -r and info["performed"] is (row["performed"] == "1")


def test_performed_steps_and_their_costs_are_the_drives_as_in_steps_csv(tmp_path):
    # the hand-written trots (a bottom level without Eq. 1's weights: unit weights) perform
    # steps every few ticks; the task and the world are the deployment's
    rows = _trace_run("deploy/scripted_gaits.toml", tmp_path, 60)
    env = LocomotionEnv(deployment="deploy/scripted_gaits.toml")
    try:
        got = _replay(env, rows)
    finally:
        env.close()
    performed = [bool(info["performed"]) for _, _, info in got[1:]]
    assert performed == [r["performed"] == "1" for r in rows[1:]]
    assert sum(performed) >= 10
    assert [r for _, r, _ in got[1:]] == pytest.approx([float(r["r_t"]) for r in rows[1:]], abs=1e-9)
    costs = [(info["tick"], info["step_cost"]) for _, _, info in got[1:] if info["step_cost"] is not None]
    steps = steps_from_trace(rows)
    assert [t for t, _ in costs] == [s["tick"] for s in steps]
    assert [c for _, c in costs] == pytest.approx([s["cost"] for s in steps], abs=1e-6)


def test_a_phase_holds_its_faults():
    env = LocomotionEnv(phase="crippled")
    try:
        env.reset(seed=0)
        env.step([0, 0, 0, 0])
        sense = env.world.step({"r0": [0, 0, 0, 0]})["r0"]
        assert sense.faults == ((0, "h"),)
    finally:
        env.close()


def test_observations_layout():
    s = Readings(force_q=((1, -1), (0, 0), (1, 1), (-1, 0)), pos_q=((1, -1), (-1, -1), (1, 1), (-1, 1)),
                 belly_contact=True, force=((5.0, -1.5), (0.0, 0.0), (3.0, 2.0), (-0.5, 0.2)),
                 pos=((0.02, -0.02), (-0.01, -0.02), (0.02, 0.0), (-0.02, 0.02)), belly_force=2.5)
    q = T.observe(s, 2, "quantized")
    assert q.tolist() == [2, 0, 1, 1, 2, 2, 0, 1] + [1, 0, 0, 0, 1, 1, 0, 1] + [1, 2]
    assert T.observation_space("quantized").contains(q)
    raw = T.observe(s, 3, "raw")
    assert raw.tolist() == pytest.approx([5.0, -1.5, 0, 0, 3.0, 2.0, -0.5, 0.2, 0.02, -0.02, -0.01, -0.02,
                                          0.02, 0.0, -0.02, 0.02, 2.5, 0, 0, 0, 1])
    assert T.observation_space("raw").contains(raw)


def test_terminal_when_fallen_or_flipped():
    assert not T.terminal(Readings())
    assert T.terminal(Readings(fallen=True))
    assert T.terminal(Readings(pose=Pose(roll=math.pi)))
    assert T.terminal(Readings(pose=Pose(pitch=-2.0)))
    assert not T.terminal(Readings(pose=Pose(roll=0.5, pitch=0.5)))


def test_bad_input_is_refused_with_what_was_expected():
    with pytest.raises(ValueError, match="command: expected one of"):
        LocomotionEnv(command="sideways")
    with pytest.raises(ValueError, match="obs: expected one of"):
        LocomotionEnv(obs="pixels")
    with pytest.raises(ValueError, match="phase: expected one of"):
        LocomotionEnv(phase="broken")
    with pytest.raises(ValueError, match="expected a robot named 'r9' with levels"):
        LocomotionEnv(robot="r9")
    with pytest.raises(ValueError, match="expected the gait drive"):
        LocomotionEnv(deployment="deploy/forage.toml")   # locomotion's judge there is the navigation ABM
    env = LocomotionEnv()
    try:
        with pytest.raises(RuntimeError, match="reset"):
            env.step([0, 0, 0, 0])
        env.reset(seed=0)
        for bad in ([0, 0, 0], [0, 0, 0, 5], [0.5, 0, 0, 0], "hold"):
            with pytest.raises(ValueError, match="action: expected 4 integers 0..4"):
                env.step(bad)
        with pytest.raises(ValueError, match="command"):
            env.reset(options={"command": 7})
    finally:
        env.close()
