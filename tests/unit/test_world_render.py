"""Off-screen rendering (TinyRenderer) and the PNG writer."""

import matplotlib.image as mpimg
import numpy as np
import pytest

from world import Simulation, frame_strip, save_png
from world.scripted_gaits import GAITS


@pytest.fixture(scope="module")
def sim():
    s = Simulation(robots=("r0", "r1"))
    yield s
    s.close()


def test_render_gives_a_non_blank_rgb_image(sim):
    img = sim.render("r0", width=160, height=120)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert img.std() > 10
    assert len(np.unique(img.reshape(-1, 3), axis=0)) >= 6      # sky, ground, body, feet
    # the robot (grey body) is in the middle of the picture
    centre = img[40:80, 50:110].astype(int)
    assert np.abs(centre - img[5:25, :].mean(axis=(0, 1))).max() > 30


def test_camera_follows_the_robot(sim):
    sim.reset()
    before = sim.render("r0", 80, 60)
    for t in range(8):
        sim.step({"r0": GAITS["forward"][t % 4]})
    after = sim.render("r0", 80, 60)
    assert after.shape == before.shape
    assert not np.array_equal(before, after)          # the ground moved under it


def test_render_validation(sim):
    with pytest.raises(ValueError):
        sim.render("r0", width=0, height=10)
    with pytest.raises(ValueError, match="unknown robot"):
        sim.render("zz")


def test_save_png_round_trip(sim, tmp_path):
    frames = [sim.render("r1", 64, 48) for _ in range(3)]
    strip = frame_strip(frames, gap=2)
    assert strip.shape == (48, 3 * 64 + 2 * 2, 3)
    path = save_png(strip, tmp_path / "strip.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    back = (mpimg.imread(path)[:, :, :3] * 255).round().astype(np.uint8)
    assert np.array_equal(back, strip)


def test_save_png_rejects_bad_shapes(tmp_path):
    with pytest.raises(ValueError):
        save_png(np.zeros((4, 4, 2), np.uint8), tmp_path / "x.png")
    with pytest.raises(ValueError):
        frame_strip([])
