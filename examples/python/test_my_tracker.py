"""A tracker's regression gate in your own CI, as a pytest test: the tracker runs on the
committed CI scene and the job fails when its error against the exact truth grows.

    pytest examples/python/test_my_tracker.py        # GATE_MM=1.0 FRAMES=300 by default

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
GATE_MM = float(os.environ.get("GATE_MM", "1.0"))
FRAMES = int(os.environ.get("FRAMES", "300"))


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
