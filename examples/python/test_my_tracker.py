"""A tracker's regression gate in your own CI, as a pytest test: the tracker runs on the
committed CI scene and the job fails when its error against the exact truth grows.

    pytest examples/python/test_my_tracker.py        # GATE_MM=12 FRAMES=119 (the whole clip)

Replace `my_tracker` with yours: it gets the simulation and its survey and returns the columns of
displacements.csv (frame, target, x_m, y_m). The JUnit XML for the CI system is written by
pytest (`--junitxml`) or, per target, by shaketrack (`out=...` writes `junit.xml`).
"""

import os
import pathlib

import pytest

import shaketrack as st

HERE = pathlib.Path(__file__).resolve().parent
SCENE = os.environ.get("SCENE", str(HERE.parents[1] / "scenes" / "ci.toml"))
# The bound on every roof target's RMSE against the exact truth, mm: set it just above what your
# tracker measures. The OpenCV example's worst target on the CI clip is 9.6 mm (a Type 3_S board,
# 5.5 px tiles; the mean over the pattern groups is 1.4 mm), shaketrack's refined trackers'
# 0.44 mm.
GATE_MM = float(os.environ.get("GATE_MM", "12"))
FRAMES = int(os.environ.get("FRAMES", "119"))


def my_tracker(sim, survey, frames):
    """The OpenCV-Python tracker of opencv_tracker.py (replace with yours)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("opencv_tracker", HERE / "opencv_tracker.py")
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)
    return ex.displacements(survey, ex.track_targets(sim, survey, frames))


@pytest.fixture(scope="module")
def sim():
    return st.Scene(SCENE).simulate()


def test_my_tracker_stays_under_the_gate(sim, tmp_path):
    rows = my_tracker(sim, sim.survey(), FRAMES)
    metrics = st.score(rows, sim, out=tmp_path / "validation", fail_above_mm=GATE_MM)
    print(f"junit.xml: {tmp_path / 'validation' / 'junit.xml'}")
    st.testing.assert_gate(metrics)
