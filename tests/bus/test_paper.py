"""The paper deployment, shortened: over the bus through the supervisor and in
one process, the same seed giving the same trace; outputs present and
consistent; a level killed mid-run resumes from its checkpoint."""
from __future__ import annotations

import csv
import json
import os
import signal
from pathlib import Path

import pytest

from .conftest import dacs, wait_for

pytestmark = pytest.mark.bus
PAPER = Path(__file__).resolve().parents[2] / "deploy" / "paper.toml"
TICKS = 800  # seed 3 performs steps in both phases by then (26; at 400 ticks none)


def check_outputs(out: Path, robot: str = "r0", where: Path | None = None) -> dict:
    """The run in ``out``: ``robot``'s checkpoints, and its report files (in ``where``,
    default ``out``) present and consistent; returns its summary."""
    where = where or out
    for f in [where / g for g in ("steps.csv", "transitions.csv", "summary.json", "report.md", "learning_run.png",
                                  "learning_intact.png", "learning_crippled.png", "gait_forward_intact.png",
                                  "gait_right_crippled.png")] + \
             [out / "checkpoints" / f"{robot}.{g}.ckpt" for g in ("locomotion", "locomotion.phase0", "gait")]:
        assert f.exists() and f.stat().st_size > 0, f
    summary = json.loads((where / "summary.json").read_text())
    steps = list(csv.DictReader(open(where / "steps.csv")))
    assert steps, f"{where / 'steps.csv'}: no performed step"
    assert list(steps[0].keys()) == ["tick", "phase", "command", "cost", "ticks"]
    assert summary["steps"] == len(steps)
    names = list(summary["phases"])
    for i, (pname, ph) in enumerate(summary["phases"].items()):
        for gait, g in ph["gaits"].items():
            assert g["steps"] == sum(1 for s in steps if int(s["phase"]) == i and s["command"] == gait)
        assert ph["transitions"]["count"] == sum(
            1 for s in csv.DictReader(open(where / "transitions.csv")) if int(s["phase"]) == i)
    assert names == ["intact", "crippled"]
    assert summary["ticks"] == sum(ph["ticks"] for ph in summary["phases"].values())
    assert all(0 <= int(s["tick"]) < summary["ticks"] and float(s["cost"]) > 0 and int(s["ticks"]) >= 1
               for s in steps)
    return summary


def test_paper_short_over_bus_equals_in_process(up_factory, tmp_path):
    a = tmp_path / "inproc"
    r = dacs("run", PAPER, "--ticks", TICKS, "--out", a, "--quiet", "--seed", 3, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    up = up_factory(PAPER, "--ticks", TICKS, "--seed", 3, name="bus")
    assert up.proc.wait(timeout=300) == 0, up.output()[-3000:]
    b = up.out
    sa, sb = check_outputs(a), check_outputs(b)
    assert sa["ticks"] == sb["ticks"] == TICKS and sa["seed"] == sb["seed"] == 3
    for f in sorted((a / "trace").iterdir()):
        assert f.read_bytes() == (b / "trace" / f.name).read_bytes(), f"trace {f.name} differs"
    assert (a / "steps.csv").read_bytes() == (b / "steps.csv").read_bytes()
    rows = (a / "trace" / "r0.locomotion.csv").read_text().splitlines()
    assert len(rows) == TICKS + 1


def test_level_killed_mid_run_resumes_from_checkpoint(up_factory):
    up = up_factory(PAPER, "--ticks", 4000, name="killed")  # time for two kills before the end
    wait_for(lambda: "ready" in up.output(), 60, what="ready")
    wait_for(lambda: (up.by_name().get("world") or {}).get("ticks", 0) > 700, 120, what="700 ticks")
    # introspection while it runs: the policy query and the echo tool
    r = dacs("policy", "r0", "locomotion", "--command", 0, "--connect", up.endpoint)
    assert r.returncode == 0, r.stderr
    pol = json.loads(r.stdout)["policy"]["forward"]
    assert pol and all(len(row["greedy"]) == 4 and row["value"] <= 0 for row in pol)
    one = ",".join(map(str, pol[0]["state"]))
    r = dacs("policy", "r0", "locomotion", "--command", 0, "--state", one, "--connect", up.endpoint)
    assert len(json.loads(r.stdout)["policy"]["forward"][0]["q"]) == 625
    r = dacs("echo", "dacs/r0/locomotion/telemetry", "--count", 3, "--json", "--connect", up.endpoint)
    lines = [json.loads(x) for x in r.stdout.splitlines()]
    assert len(lines) == 3 and all(x["type"] == "telemetry" and "r_t" in x["data"] for x in lines)

    pid = up.by_name()["r0.locomotion"]["pid"]
    os.kill(pid, signal.SIGKILL)
    # then the level above: the locomotion level learns the ticks it skipped without a judgement
    wait_for(lambda: (up.by_name().get("world") or {}).get("ticks", 0) > 1400
             and (up.by_name().get("r0.locomotion") or {}).get("pid") not in (None, pid), 120,
             what="1400 ticks, locomotion restarted")
    os.kill(up.by_name()["r0.gait"]["pid"], signal.SIGKILL)
    assert up.proc.wait(timeout=300) == 0, up.output()[-3000:]
    for level in ("locomotion", "gait"):
        log = (up.out / "logs" / f"r0.{level}.log").read_text()
        assert "resumed from" in log and "restart 1" in log, level
    summary = check_outputs(up.out)
    assert summary["ticks"] == 4000
    ticks = [int(r.split(",")[0]) for r in (up.out / "trace" / "r0.locomotion.csv").read_text().splitlines()[1:]]
    assert max(ticks) == 3999


def test_init_and_frozen_over_the_bus_equal_in_process(up_factory, tmp_path):
    from dacs_bus.checkpoint import load_checkpoint

    first = tmp_path / "first"
    r = dacs("run", PAPER, "--ticks", 240, "--out", first, "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    replay = ("--ticks", 120, "--init", first, "--init-phase", 0, "--set", "locomotion.frozen=true")
    up = up_factory(PAPER, *replay, name="frozen_bus")
    assert up.proc.wait(timeout=300) == 0, up.output()[-3000:]
    r = dacs("run", PAPER, *replay, "--out", tmp_path / "frozen_inproc", "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    learner = lambda d, f: load_checkpoint(d / "checkpoints" / f)[0]["plugin"]["abm"]["learner"]  # noqa: E731
    learned = learner(first, "r0.locomotion.phase0.ckpt")
    assert learner(up.out, "r0.locomotion.ckpt") == learned      # each service started from it,
    for f in ("r0.locomotion.csv", "r0.gait.csv"):               # and both ways replay it alike
        assert (up.out / "trace" / f).read_bytes() == (tmp_path / "frozen_inproc" / "trace" / f).read_bytes()
