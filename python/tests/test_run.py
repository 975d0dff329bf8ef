"""The closed loop from Python is `shaketrack run`."""

import json

import pytest

from conftest import SCENE

FRAMES = 4


def test_run_scores_as_the_cli(sim, cli, tmp_path):
    got = sim.run(tmp_path / "py", methods=["refined"], max_frames=FRAMES)
    cli("run", SCENE, "--out", tmp_path / "cli", "--method", "refined", "--plane", "fixed",
        "--max-frames", FRAMES)
    want = json.loads((tmp_path / "cli" / "validation-refined" / "metrics.json").read_text())
    assert set(got) == {"refined"}
    assert got["refined"]["frames"] == want["frames"] == [0, FRAMES - 1]
    key = lambda m: [(t["target"], t["direction"], t["exact"]["value"]) for t in m["targets"]]
    assert key(got["refined"]) == key(want)
    for name in ("targets.csv", "camera.csv"):
        assert (tmp_path / "py" / "truth" / name).read_bytes() == (
            tmp_path / "cli" / "truth" / name).read_bytes()


def test_run_never_replaces_a_users_folder(sim, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "data.csv").write_text("1,2,3")
    with pytest.raises(Exception, match="mine"):
        sim.run(mine, max_frames=2)
    assert (mine / "data.csv").read_text() == "1,2,3"


def test_progress_is_told_every_frame_and_its_exception_is_raised(sim, tmp_path):
    seen = []
    sim.run(tmp_path / "p", max_frames=FRAMES, progress=lambda d, n: seen.append((d, n)))
    assert seen == [(k, FRAMES) for k in range(1, FRAMES + 1)]

    def boom(done, total):
        raise RuntimeError(f"stop at {done}")

    with pytest.raises(RuntimeError, match="stop at 1"):
        sim.run(tmp_path / "q", max_frames=FRAMES, progress=boom)
