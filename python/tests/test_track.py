"""The built-in analysis from Python: the CLI's `track` on the same frames, byte for byte."""

import cv2
import numpy as np
import pytest

import shaketrack as st

FRAMES = 8


@pytest.fixture(scope="module")
def simulated(cli, tmp_path_factory):
    from conftest import SCENE

    out = tmp_path_factory.mktemp("frames") / "sim"
    cli("simulate", SCENE, "--out", out, "--max-frames", FRAMES)
    return out


@pytest.fixture(scope="module")
def cli_track(cli, simulated, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli-track") / "track"
    cli("track", "--frames", simulated / "frames", "--survey", simulated / "survey.toml",
        "--out", out, "--method", "refined", "--plane", "fixed")
    return out


def same_displacements(a, b):
    return (a / "displacements.csv").read_bytes() == (b / "displacements.csv").read_bytes()


def test_a_folder_tracks_as_the_cli_does(simulated, cli_track, tmp_path):
    r = st.track(simulated / "survey.toml", folder=simulated / "frames", out=tmp_path / "t")
    assert r.dir == tmp_path / "t"
    assert same_displacements(r.dir, cli_track)
    assert (r.dir / "camera.csv").read_bytes() == (cli_track / "camera.csv").read_bytes()


def test_arrays_track_as_their_files(simulated, cli_track, tmp_path):
    files = sorted((simulated / "frames").glob("frame_*.png"))
    rgb = np.stack([cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB) for f in files])
    r = st.track(simulated / "survey.toml", rgb, out=tmp_path / "arrays")
    assert same_displacements(r.dir, cli_track)
    assert r.x_m.shape == (FRAMES, len(r.target))
    assert list(r.frame) == list(range(FRAMES))
    assert np.all(r.status == "tracked")


def test_the_simulations_frames_track_without_files(sim, simulated, cli_track, tmp_path):
    frames = (f for _, f in sim.frames(0, FRAMES))
    r = st.track(simulated / "survey.toml", frames, out=tmp_path / "lazy")
    assert same_displacements(r.dir, cli_track)
    # Without `out`, the arrays come back and nothing is left behind.
    again = st.track(simulated / "survey.toml", (f for _, f in sim.frames(0, 3)))
    assert again.dir is None and again.x_m.shape[0] == 3
    assert np.array_equal(again.x_m, r.x_m[:3])


def test_frames_of_another_size_or_type_are_refused(sim, simulated, tmp_path):
    a = np.zeros((2, 64, 64, 3), np.uint8)
    with pytest.raises(st.TrackError, match="frame 0 is 64x64 pixels but the survey"):
        st.track(simulated / "survey.toml", a, out=tmp_path / "size")
    first, small = sim.frame(0), np.zeros((32, 32, 3), np.uint8)
    with pytest.raises(st.TrackError, match="frame 1 .*size 32x32 differs from the first frame's 3840x2160"):
        st.track(simulated / "survey.toml", [first, small], out=tmp_path / "size")
    with pytest.raises(ValueError, match="uint8"):
        st.track(simulated / "survey.toml", [np.zeros((64, 64), np.float32)], out=tmp_path / "t")
    with pytest.raises(ValueError, match="exactly one of"):
        st.track(simulated / "survey.toml", a, folder=simulated / "frames", out=tmp_path / "two")
    assert not (tmp_path / "size").exists() and not (tmp_path / "t").exists()


def test_an_existing_folder_is_never_overwritten(simulated, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("my data")
    with pytest.raises(st.TrackError):
        st.track(simulated / "survey.toml", folder=simulated / "frames", out=mine)
    assert (mine / "notes.txt").read_text() == "my data"


def test_progress_counts_the_frames_tracked(sim, simulated, tmp_path):
    seen = []
    frames = np.stack([f for _, f in sim.frames(0, 3)])
    st.track(simulated / "survey.toml", frames, progress=lambda d, n: seen.append((d, n)))
    assert seen == [(1, 3), (2, 3), (3, 3)]
    seen.clear()
    st.track(simulated / "survey.toml", folder=simulated / "frames", frame_count=2,
             progress=lambda d, n: seen.append((d, n)))
    assert [d for d, _ in seen] == [1, 2] and seen[0][1] > 0
