"""Fixtures of the package's tests: the repository, the CLI binary they compare with, a scene.

The tests compare the package with the command line: the binary is `$SHAKETRACK_BIN`, else the
repository's `target/release/shaketrack` (built by `cargo build --release`); without it they fail
with that message rather than skip.
"""

import os
import pathlib
import subprocess

import pytest

import shaketrack as st

REPO = pathlib.Path(__file__).resolve().parents[2]
#: The scene the tests simulate: the committed CI scene (`$SHAKETRACK_TEST_SCENE` overrides it).
SCENE = pathlib.Path(os.environ.get("SHAKETRACK_TEST_SCENE", REPO / "scenes" / "ci.toml"))


def cli_path() -> pathlib.Path:
    p = pathlib.Path(os.environ.get("SHAKETRACK_BIN", REPO / "target" / "release" / "shaketrack"))
    if not p.exists():
        raise RuntimeError(f"{p}: no shaketrack binary (run `cargo build --release` first)")
    return p


@pytest.fixture(scope="session")
def cli():
    exe = cli_path()

    def run(*args, check=True):
        r = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
        if check and r.returncode != 0:
            raise AssertionError(f"shaketrack {' '.join(map(str, args))} failed:\n{r.stderr}")
        return r

    return run


@pytest.fixture(scope="session")
def scene():
    return st.Scene(SCENE)


@pytest.fixture(scope="session")
def sim(scene):
    return scene.simulate()
