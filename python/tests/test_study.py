"""A study file from Python: sharded as `study --shard`, its runs the CLI's runs."""

import json

from conftest import REPO

import shaketrack as st


def tiny(tmp_path):
    scene = REPO / "scenes" / "cd-phase2" / "mid07.toml"
    f = tmp_path / "tiny.toml"
    f.write_text(
        f'name = "tiny"\nscenes = ["{scene}"]\nmax_frames = 3\nseeds = 1\nfirst_seed = 7\n'
        '[[axis]]\nkey = "duration_s"\nvalues = [12.0]\n'
        '[[axis]]\nkey = "camera.exposure_s"\nname = "exp"\nvalues = [0.001, 0.0005]\n'
    )
    return f


def test_shards_run_their_runs_and_aggregate(cli, tmp_path):
    f, out = tiny(tmp_path), tmp_path / "out"
    first = st.run_study(f, out, shard="0/2")
    assert first["failed"] == [] and (first["runs_done"], first["runs_total"]) == (1, 2)
    listed = cli("study", f, "--out", out, "--unfinished").stdout.strip()
    assert listed == "1", listed
    second = st.run_study(f, out, shard="1/2")
    assert (second["runs_done"], second["runs_total"]) == (2, 2)
    runs = sorted((out / "runs").iterdir())
    assert len(runs) == 2
    for r in runs:
        m = json.loads((r / "validation-refined" / "metrics.json").read_text())
        assert m["frames"][1] - m["frames"][0] + 1 == 3
    assert (out / "summary").is_dir()


def test_a_bad_shard_is_refused(tmp_path):
    import pytest

    with pytest.raises(ValueError, match="2/2"):
        st.run_study(tiny(tmp_path), tmp_path / "out", shard="2/2")
