"""Bad scenes and surveys raise exceptions that name the file and the line."""

import pytest

import shaketrack as st


def test_a_scene_syntax_error_names_file_and_line(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('name = "x"\nseed = 1\nduration_s = [oops\n')
    with pytest.raises(st.SceneError, match=r"bad\.toml:3:"):
        st.Scene(p)


def test_a_scene_value_error_names_file_line_and_key(tmp_path):
    p = tmp_path / "neg.toml"
    p.write_text('name = "x"\nseed = 1\nduration_s = -5.0\n')
    with pytest.raises(st.SceneError, match=r"neg\.toml:3:\d+: duration_s"):
        st.Scene(p)


def test_a_missing_scene_names_the_file(tmp_path):
    with pytest.raises(st.SceneError, match="nothing-here.toml"):
        st.Scene(tmp_path / "nothing-here.toml")


def test_scene_errors_are_shaketrack_errors():
    assert issubclass(st.SceneError, st.ShaketrackError)
    assert issubclass(st.SurveyError, st.ShaketrackError)
    assert issubclass(st.ShaketrackError, Exception)


def test_a_survey_error_names_file_and_line(tmp_path):
    p = tmp_path / "survey.toml"
    p.write_text('format = "shaketrack-survey-1"\n\n[camera]\nfx = "a"\n')
    with pytest.raises(st.SurveyError, match=r"survey\.toml:4:"):
        st.track(p, folder=tmp_path, out=tmp_path / "never")
    assert not (tmp_path / "never").exists()


def test_bad_method_and_plane_are_refused(sim, tmp_path):
    with pytest.raises(ValueError, match="method"):
        sim.run(tmp_path / "r", methods=["magic"])
    with pytest.raises(ValueError, match="plane"):
        sim.run(tmp_path / "r", plane="curved")


def test_a_survey_is_never_written_over_a_file(sim, tmp_path):
    p = tmp_path / "survey.toml"
    p.write_text("mine")
    with pytest.raises(st.ShaketrackError, match="exists"):
        sim.write_survey(p)
    assert p.read_text() == "mine"


def test_check_reports_the_table_input(scene, cli):
    from conftest import SCENE

    c = scene.check()
    printed = cli("scene", "check", SCENE).stdout
    line = next(l for l in printed.splitlines() if l.startswith("table input"))
    for a, v in zip("XYZ", c["table_peak_stroke_m"]):
        assert f"{a} {v:.3f}" in line.split("stroke")[1], (line, c)
    assert len(c["roof_peak_displacement_m"]) == 2


def test_the_survey_is_the_written_file(sim, tmp_path):
    import tomllib

    p = sim.write_survey(tmp_path / "survey.toml")
    assert sim.survey() == tomllib.loads(p.read_text())
    assert {t["id"] for t in sim.survey()["moving"]} <= set(sim.target_ids)
