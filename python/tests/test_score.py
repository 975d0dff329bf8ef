"""Scoring from Python: a perturbed truth gives back the error injected into it."""

import json

import numpy as np
import pytest

import shaketrack as st

FRAMES = 0  # set from the scene: the frames scored (the whole CI clip)


@pytest.fixture(scope="module", autouse=True)
def frames(sim):
    global FRAMES
    FRAMES = min(240, sim.frame_count)
    assert FRAMES >= 100


def perturbed(sim, ex_m, ey_m):
    """The exact roof displacements from frame 0, plus `ex_m[k, j]`, `ey_m[k, j]`, as the columns
    of displacements.csv."""
    t = sim.targets(0, FRAMES)
    roof = [j for j, d in enumerate(sim.scene.targets) if d["mount"] == "roof"]
    d = t["displacement_m"][:, roof, :2] - t["displacement_m"][0, roof, :2]
    n, m = d.shape[:2]
    return roof, {
        "frame": np.repeat(t["frame"], m),
        "target": [t["target"][j] for j in roof] * n,
        "x_m": (d[:, :, 0] + ex_m[:n, :m]).reshape(-1),
        "y_m": (d[:, :, 1] + ey_m[:n, :m]).reshape(-1),
    }


def injected(m):
    k = np.arange(FRAMES)[:, None]
    j = np.arange(m)[None, :]
    ex = 1e-3 * (0.2 + 0.05 * j) * np.sin(2 * np.pi * k / 37.0 + j)
    ey = np.full((FRAMES, m), 0.3e-3) * (1 + (j % 3))
    return ex, ey


def test_a_perturbed_truth_scores_the_injected_error(sim, tmp_path):
    m = sum(d["mount"] == "roof" for d in sim.scene.targets)
    ex, ey = injected(m)
    roof, cols = perturbed(sim, ex, ey)
    metrics = st.score(cols, sim, out=tmp_path / "validation")
    assert metrics["frames"] == [0, FRAMES - 1]
    ids = [sim.target_ids[j] for j in roof]
    seen = 0
    for t in metrics["targets"]:
        j = ids.index(t["target"])
        want = np.sqrt(np.mean((ex if t["direction"] == "X" else ey)[:, j] ** 2))
        assert abs(t["exact"]["value"] - want) < 1e-8, (t["target"], t["direction"])
        assert t["exact"]["valid"] == FRAMES
        seen += 1
    assert seen == 2 * m
    # The folder the CLI's validate writes, report and all.
    assert json.loads((tmp_path / "validation" / "metrics.json").read_text())["frames"] == [
        0, FRAMES - 1]
    assert (tmp_path / "validation" / "report.html").exists()


def test_the_exact_truth_scores_zero_and_a_dataframe_is_read(sim):
    pd = pytest.importorskip("pandas")
    m = sum(d["mount"] == "roof" for d in sim.scene.targets)
    zero = np.zeros((FRAMES, m))
    _, cols = perturbed(sim, zero, zero)
    metrics = st.score(pd.DataFrame(cols), sim)
    worst = max(t["exact"]["value"] for t in metrics["targets"])
    assert worst < 1e-8


def test_a_lost_sample_is_not_scored(sim):
    m = sum(d["mount"] == "roof" for d in sim.scene.targets)
    zero = np.zeros((FRAMES, m))
    _, cols = perturbed(sim, zero, zero)
    cols["x_m"][5 * m] = np.nan  # frame 5, the first roof target
    metrics = st.score(cols, sim)
    first = [t for t in metrics["targets"] if t["target"] == cols["target"][0]]
    assert {t["exact"]["valid"] for t in first} == {FRAMES - 1}


def test_scoring_a_truth_folder_equals_scoring_the_simulation(sim, tmp_path):
    m = sum(d["mount"] == "roof" for d in sim.scene.targets)
    ex, ey = injected(m)
    _, cols = perturbed(sim, ex, ey)
    truth = sim.write_truth(tmp_path / "truth-out", 0, FRAMES)
    a = st.score(cols, sim)
    b = st.score(cols, truth)
    assert [t["exact"]["value"] for t in a["targets"]] == [t["exact"]["value"] for t in b["targets"]]


def test_bad_columns_are_refused(sim):
    with pytest.raises(ValueError, match="no column x_m"):
        st.score({"frame": [0], "target": ["r1-t1"], "y_m": [0.0]}, sim)
    with pytest.raises(ValueError, match="whole frame numbers"):
        st.score({"frame": [0.5], "target": ["r1-t1"], "x_m": [0.0], "y_m": [0.0]}, sim)
    with pytest.raises(st.ScoreError, match="no-such-target"):
        st.score({"frame": [0, 1], "target": ["no-such-target"] * 2, "x_m": [0.0, 0.0],
                  "y_m": [0.0, 0.0]}, sim)


def test_the_gate_passes_above_and_fails_below_the_injected_error(sim, tmp_path):
    m = sum(d["mount"] == "roof" for d in sim.scene.targets)
    ex, ey = injected(m)
    _, cols = perturbed(sim, ex, ey)
    worst_mm = 1e3 * max(np.sqrt(np.mean(e ** 2, axis=0)).max() for e in (ex, ey))
    ok = st.score(cols, sim, fail_above_mm=worst_mm * 1.001)
    assert ok["gate"]["failures"] == 0
    st.testing.assert_gate(ok)
    bad = st.score(cols, sim, out=tmp_path / "v", fail_above_mm=0.5)
    failed = st.testing.gate_failures(bad)
    # Exactly the target cases whose injected RMS is above the bound fail.
    rms = {d: np.sqrt(np.mean(e ** 2, axis=0)) for d, e in (("X", ex), ("Y", ey))}
    want = {f"{t} {d}" for d in "XY" for j, t in enumerate(cols["target"][:m])
            if rms[d][j] > 0.5e-3}
    assert {c["name"] for c in failed if c["target"] is not None} == want
    with pytest.raises(AssertionError, match="exceeds 0.5 mm"):
        st.testing.assert_gate(bad)
    junit = (tmp_path / "v" / "junit.xml").read_text()
    assert f'failures="{bad["gate"]["failures"]}"' in junit


def test_the_gate_and_its_junit_are_the_clis(sim, cli, tmp_path):
    m = sum(d["mount"] == "roof" for d in sim.scene.targets)
    ex, ey = injected(m)
    _, cols = perturbed(sim, ex, ey)
    track = st.write_track_folder(cols, tmp_path / "track", sim.scene.frame_rate_hz,
                                  sim.scene.start_time_s)
    truth = sim.write_truth(tmp_path / "sim", 0, FRAMES)
    r = cli("validate", "--track", track, "--truth", truth, "--out", tmp_path / "cli",
            "--fail-above-mm", "0.5", check=False)
    assert r.returncode == 3, r.stderr
    got = st.score(track, truth, out=tmp_path / "py", fail_above_mm=0.5)
    def junit(d):  # the build's version aside (the binary may be another build than the module)
        return [l for l in (d / "junit.xml").read_text().splitlines() if '"version"' not in l]

    assert junit(tmp_path / "py") == junit(tmp_path / "cli")
    assert got["gate"]["failures"] > 0
    with pytest.raises(ValueError, match="threshold"):
        st.score(track, truth, fail_above_mm=-1.0)
