"""Robots that share what they learn, over the bus: deploy/collective_shared.toml (four
robots, locomotion shared every 50 ticks) gives the same traces under ``dacs up`` and
``dacs run``, and the exchanges change what the robots do from the first one on; a dead
peer does not hang the others' lockstep."""
from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from .conftest import dacs, wait_for

pytestmark = pytest.mark.bus
SHARED = Path(__file__).resolve().parents[2] / "deploy" / "collective_shared.toml"
TICKS = 120  # two exchanges: at the ends of ticks 49 and 99


def rows(path: Path) -> list[str]:
    return path.read_text().splitlines()[1:]


def test_collective_shared_over_bus_equals_in_process_and_sharing_changes_the_runs(up_factory, tmp_path):
    text = SHARED.read_text()
    assert text.rstrip().endswith('kind = "paper"')
    shared = tmp_path / "shared.toml"  # the shipped file without its report (figures of 4 robots: slow)
    shared.write_text(text[:text.index("[report]")])
    a = tmp_path / "inproc"
    r = dacs("run", shared, "--ticks", TICKS, "--out", a, "--quiet", timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    up = up_factory(shared, "--ticks", TICKS, name="bus")
    assert up.proc.wait(timeout=600) == 0, up.output()[-3000:]
    traces = sorted(p.name for p in (a / "trace").iterdir())
    assert traces == sorted(f"r{i}.{lv}.csv" for i in range(4) for lv in ("gait", "locomotion"))
    for name in traces:
        assert (a / "trace" / name).read_bytes() == (up.out / "trace" / name).read_bytes(), f"trace {name} differs"
    # the same robots without [sharing]: the same until the first exchange, then not
    alone = tmp_path / "alone.toml"
    alone.write_text(text[:text.index("[sharing]")])
    b = tmp_path / "alone"
    r = dacs("run", alone, "--ticks", TICKS, "--out", b, "--quiet", timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    differs = 0
    for i in range(4):
        x, y = rows(a / "trace" / f"r{i}.locomotion.csv"), rows(b / "trace" / f"r{i}.locomotion.csv")
        assert x[:50] == y[:50] and len(x) == len(y) == TICKS
        differs += x[50:] != y[50:]
    assert differs >= 2, "the exchanges changed no robot's actions"


def two_robots(tmp_path: Path, ticks: int) -> Path:
    """collective_shared.toml cut to r0 and r1, intact, exchanging every 10 ticks; a dead
    level is restarted only after the run (backoff), so it stays dead."""
    text = SHARED.read_text()
    head = text[:text.index("[[phases]]")] + "[restart]\nbackoff_s = 600\n\n"
    robots = text[text.index("[[robots]]"):text.index('[[robots]]\nname = "r2"')]
    f = tmp_path / "two.toml"
    f.write_text(head + f'[[phases]]\nname = "intact"\nticks = {ticks}\n\n' + robots
                 + '[sharing]\nlevels = ["locomotion"]\nevery = 10\n')
    return f


def test_a_dead_peer_is_left_out_of_the_exchanges(up_factory, tmp_path):
    ticks = 1500  # long enough that r1 is killed mid-run on a fast machine (250 ticks took 4 s)
    up = up_factory(two_robots(tmp_path, ticks), name="dead")
    wait_for(lambda: (up.by_name().get("r0.locomotion") or {}).get("ticks", 0) >= 40, timeout=300,
             what="r0.locomotion past tick 40")
    pid = up.by_name()["r1.locomotion"]["pid"]
    os.kill(pid, signal.SIGKILL)
    assert up.proc.wait(timeout=300) == 0, up.output()[-3000:]
    r0 = rows(up.out / "trace" / "r0.locomotion.csv")
    assert int(r0[-1].split(",")[0]) == ticks - 1  # r0 went on to the end
    log = (up.out / "logs" / "r0.locomotion.log").read_text()
    assert "peer r1 is gone" in log and "without r1" in log


@pytest.mark.slow
def test_a_newcomer_over_bus_equals_in_process(up_factory, tmp_path):
    f = two_robots(tmp_path, 60)
    text = f.read_text().replace('levels_from = "r0"', 'levels_from = "r0"\njoin_phase = 1')
    text = text.replace('[[robots]]', '[[phases]]\nname = "joined"\nticks = 60\n\n[[robots]]', 1)
    f.write_text(text)
    a = tmp_path / "inproc"
    r = dacs("run", f, "--out", a, "--quiet", timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    up = up_factory(f, name="bus")
    assert up.proc.wait(timeout=600) == 0, up.output()[-3000:]
    for name in ("r0.locomotion.csv", "r0.gait.csv", "r1.locomotion.csv", "r1.gait.csv"):
        assert (a / "trace" / name).read_bytes() == (up.out / "trace" / name).read_bytes(), f"trace {name} differs"
    assert rows(a / "trace" / "r1.locomotion.csv")[0].startswith("60,1,")  # it joined at phase 1
