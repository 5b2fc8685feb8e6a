"""dacs_bus.timing: events of several processes lined up per tick."""
from dacs_bus import timing


def test_summarize_lines_up_events_per_tick(tmp_path):
    world, level = [], []
    for k in range(10):
        t0 = 1_000_000 * k
        world += [f"{t0}\tworld.sense_out\t{k}", f"{t0 + 700_000}\tworld.act_in\t{k}"]
        level += [f"{t0 + 200_000 + 1000 * (k % 3)}\tlocomotion.sense_in\t{k}",
                  f"{t0 + 999_000}\tlocomotion.sense_in\t{k}"]  # a resend: the first time counts
    (tmp_path / "1.tsv").write_text("\n".join(world) + "\n")
    (tmp_path / "2.tsv").write_text("\n".join(level) + "\n")
    s = timing.summarize(tmp_path, skip=0)
    assert list(s) == ["world.sense_out", "locomotion.sense_in", "world.act_in", "next world.sense_out"]
    assert s["locomotion.sense_in"]["median_us"] == 201 and s["locomotion.sense_in"]["p90_us"] == 202
    assert s["world.act_in"]["median_us"] == 700 and s["next world.sense_out"] == {
        "median_us": 1000, "p90_us": 1000, "ticks": 9}


def test_mark_records_only_when_on(monkeypatch):
    monkeypatch.setattr(timing, "_events", [])
    monkeypatch.setattr(timing, "ENABLED", False)
    timing.mark("x", 1)
    assert timing._events == []
    monkeypatch.setattr(timing, "ENABLED", True)
    timing.mark("x", 2)
    assert [(e, k) for _, e, k in timing._events] == [("x", 2)]
