"""Frames and crops from Python are the bytes of the CLI's frame files."""

import threading
import time

import cv2
import numpy as np
import pytest


@pytest.fixture(scope="module")
def cli_frames(cli, tmp_path_factory):
    """Frames 0 and 1 as `shaketrack simulate` writes them (PNG, RGB)."""
    from conftest import SCENE

    out = tmp_path_factory.mktemp("simulate") / "sim"
    cli("simulate", SCENE, "--out", out, "--max-frames", 2)
    files = sorted((out / "frames").glob("frame_*.png"))
    assert len(files) == 2, files
    return [cv2.cvtColor(cv2.imread(str(f), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGR2RGB) for f in files]


def test_whole_frames_equal_the_cli_files(sim, cli_frames):
    for k, ref in enumerate(cli_frames):
        got = sim.frame(k)
        assert got.dtype == np.uint8 and got.shape == ref.shape
        assert np.array_equal(got, ref), f"frame {k}: {np.count_nonzero(got != ref)} bytes differ"


def test_crops_equal_the_cli_pixels(sim, cli_frames):
    ref = cli_frames[1]
    h, w, _ = ref.shape
    windows = sim.target_windows(1, 96) + [(0, 0, 17, 33), (w - 40, h - 25, 40, 25), (1001, 7, 1, 1)]
    # A fresh simulation: the crops are rendered lazily, tile by tile, not cut from a whole frame.
    fresh = sim.scene.simulate()
    crops = fresh.crops(1, windows)
    for (x, y, cw, ch), c in zip(windows, crops):
        assert c.shape == (ch, cw, 3)
        assert np.array_equal(c, ref[y:y + ch, x:x + cw]), (x, y, cw, ch)
        assert np.array_equal(fresh.crop(1, x, y, cw, ch), c)


def test_crops_outside_the_frame_replicate_its_border(sim, cli_frames):
    ref = cli_frames[0]
    padded = np.pad(ref, ((8, 8), (8, 8), (0, 0)), mode="edge")
    c = sim.crop(0, -8, -8, 40, 30)
    assert np.array_equal(c, padded[0:30, 0:40])


def test_bad_crops_are_refused(sim):
    with pytest.raises(ValueError, match="frame 999999"):
        sim.crop(999999, 0, 0, 8, 8)
    with pytest.raises(ValueError, match="crop of 0 x 8"):
        sim.crop(0, 0, 0, 0, 8)
    with pytest.raises(ValueError, match="expected 1 to"):
        sim.crop(0, 0, 0, 100000, 8)


def test_frames_iterate_in_order(sim, cli_frames):
    got = list(sim.frames(0, 2))
    assert [k for k, _ in got] == [0, 1]
    assert all(np.array_equal(f, r) for (_, f), r in zip(got, cli_frames))


def test_rendering_releases_the_interpreter(scene):
    """Another Python thread runs while a frame renders (the GIL is released)."""
    sim = scene.simulate()
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.005)

    t = threading.Thread(target=count)
    t.start()
    start = time.perf_counter()
    sim.frame(5)
    end = time.perf_counter()
    done.set()
    t.join()
    during = [x for x in ticks if start < x < end]
    assert end - start > 0.1 and len(during) >= 5, (end - start, len(during))
