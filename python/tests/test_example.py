"""The page a new user copies first runs, and scores below its stated bound."""

import importlib.util

from conftest import REPO, SCENE

#: The example's bound on its mean RMSE against the exact truth over the CI scene's first
#: frames, mm (it measured well under half of this).
BOUND_MM = 2.0
FRAMES = 119  # the whole CI clip


def load_example():
    path = REPO / "examples" / "python" / "opencv_tracker.py"
    spec = importlib.util.spec_from_file_location("opencv_tracker", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_opencv_example_scores_below_its_bound(tmp_path, capsys):
    ex = load_example()
    metrics = ex.main([str(SCENE), "--frames", str(FRAMES), "--out", str(tmp_path / "v")])
    x, y = metrics["summary"]["avg_rmse_exact_m"]
    assert max(x, y) * 1e3 < BOUND_MM, (x, y)
    assert len(metrics["targets"]) >= 2 * 20
    assert "mean RMSE against the exact truth" in capsys.readouterr().out
    assert (tmp_path / "v" / "report.html").exists()


def test_the_pytest_gate_example_passes_and_fails_as_its_bound_says(tmp_path):
    import os
    import subprocess
    import sys

    test = REPO / "examples" / "python" / "test_my_tracker.py"

    def gate(mm):
        env = dict(os.environ, GATE_MM=str(mm), FRAMES="60", SCENE=str(SCENE))
        return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                               str(test), f"--junitxml={tmp_path / f'{mm}.xml'}"],
                              capture_output=True, text=True, env=env, cwd=tmp_path)

    ok = gate(12)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    bad = gate(0.1)
    assert bad.returncode == 1 and "gate cases failed" in bad.stdout, bad.stdout
    assert 'failures="1"' in (tmp_path / "0.1.xml").read_text()


def test_the_readme_snippet_runs(tmp_path, monkeypatch):
    """The README's "From Python" code, with the example as `my_tracker`, runs as written."""
    text = (REPO / "README.md").read_text()
    part = text[text.index("## From Python"):]
    code = part[part.index("```python\n") + 10:]
    code = code[: code.index("```")]
    ex = load_example()
    monkeypatch.chdir(tmp_path)
    scope = {"my_tracker": lambda sim, survey: ex.displacements(
        survey, ex.track_targets(sim, survey, sim.frame_count))}
    exec(compile(code.replace('"scenes/ci.toml"', repr(str(SCENE))), "README.md", "exec"), scope)
    assert scope["metrics"]["gate"]["failures"] == 0
    assert set(scope["builtin"]) == {"refined"}
    assert (tmp_path / "validation" / "junit.xml").exists()
    assert (tmp_path / "ci-run" / "validation-refined" / "metrics.json").exists()
