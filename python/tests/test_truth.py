"""The truth arrays are the values of the CLI's truth folder."""

import csv

import numpy as np
import pytest

FRAMES = 30
# Half a unit of the last digit the files print (6, 9 and 12 decimals), and the float's own
# rounding of the printed number.
HALF6, HALF9, HALF12 = 5e-7 + 1e-12, 5e-10 + 1e-14, 5e-13 + 1e-15


@pytest.fixture(scope="module")
def truth_dir(cli, tmp_path_factory):
    from conftest import SCENE

    out = tmp_path_factory.mktemp("truth") / "sim"
    cli("simulate", SCENE, "--out", out, "--truth-only", "--max-frames", FRAMES)
    return out / "truth"


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_targets_equal_targets_csv(sim, truth_dir):
    rows = read(truth_dir / "targets.csv")
    t = sim.targets(0, FRAMES)
    m = len(t["target"])
    assert len(rows) == FRAMES * m
    assert list(t["frame"]) == list(range(FRAMES))
    for r in rows:
        k, j = int(r["frame"]), t["target"].index(r["target"])
        # Each value to the digits the file prints.
        assert abs(t["time_s"][k, j] - float(r["time_s"])) <= HALF6
        for a, c in enumerate("xyz"):
            assert abs(t["centre_m"][k, j, a] - float(r[f"{c}_m"])) <= HALF6
            assert abs(t["displacement_m"][k, j, a] - float(r[f"d{c}_m"])) <= HALF9
        assert abs(t["pixel"][k, j, 0] - float(r["u_px"])) <= HALF6
        assert abs(t["pixel"][k, j, 1] - float(r["v_px"])) <= HALF6


def test_camera_and_table_equal_their_csvs(sim, truth_dir):
    cam, table = read(truth_dir / "camera.csv"), read(truth_dir / "table.csv")
    c = sim.camera(0, FRAMES)
    assert len(cam) == len(table) == FRAMES
    for k, (r, s) in enumerate(zip(cam, table)):
        assert int(r["frame"]) == c["frame"][k] == k
        assert abs(c["time_s"][k] - float(r["time_s"])) <= HALF6
        for a, n in enumerate(("rx", "ry", "rz")):
            assert abs(c["rvec"][k, a] - float(r[n])) <= HALF12
        for a, n in enumerate("xyz"):
            assert abs(c["tvec"][k, a] - float(r[f"t{n}_m"])) <= HALF6
            assert abs(c["centre_m"][k, a] - float(r[f"centre_{n}_m"])) <= HALF6
            assert abs(c["table_m"][k, a] - float(s[f"{n}_m"])) <= HALF9


def test_accelerometers_equal_their_csv(sim, truth_dir):
    rows = read(truth_dir / "accelerometers.csv")
    a = sim.accelerometers()
    assert a["data"].shape == (len(rows), len(a["channels"]))
    assert a["sample_rate_hz"] == 256.0
    for i in (0, 1, len(rows) // 2, len(rows) - 1):
        assert abs(a["time_s"][i] - float(rows[i]["time_s"])) <= HALF6
        for j, ch in enumerate(a["channels"]):
            assert abs(a["data"][i, j] - float(rows[i][f"{ch}_m_s2"])) <= HALF9


def test_truth_folder_from_python_is_the_cli_folder(sim, truth_dir, tmp_path):
    """write_truth writes the same files, byte for byte (provenance aside)."""
    got = sim.write_truth(tmp_path / "py", 0, FRAMES)
    for name in ("targets.csv", "camera.csv", "table.csv", "accelerometers.csv"):
        assert (got / name).read_bytes() == (truth_dir / name).read_bytes(), name


def test_frames_out_of_the_scene_are_refused(sim):
    with pytest.raises(ValueError, match="the scene has frames 0.."):
        sim.targets(0, sim.frame_count + 1)
    with pytest.raises(ValueError):
        sim.camera(5, 2)
