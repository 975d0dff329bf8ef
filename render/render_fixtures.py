#!/usr/bin/env python3
"""Renders every fixture scene under tests/fixtures/render-mitsuba/*/scene.json with Mitsuba 3
into mitsuba.png (16-bit linear RGB) beside it, and records the renderer and timing in
mitsuba.json. First write the scenes with
    REGENERATE=1 cargo test --release --test render_fixtures
then run
    python3 render/render_fixtures.py [--variant scalar_rgb]
"""
import argparse
import glob
import json
import os
import subprocess
import sys

here = os.path.dirname(os.path.abspath(__file__))
root = os.path.dirname(here)

ap = argparse.ArgumentParser()
ap.add_argument("--variant", default="scalar_rgb")
ap.add_argument("--dir", default=os.path.join(root, "tests", "fixtures", "render-mitsuba"))
a = ap.parse_args()
scenes = sorted(glob.glob(os.path.join(a.dir, "*", "scene.json")))
if not scenes:
    sys.exit("no scene.json found: run REGENERATE=1 cargo test --release --test render_fixtures first")
for s in scenes:
    d = os.path.dirname(s)
    out = subprocess.run(
        [sys.executable, os.path.join(here, "export_mitsuba.py"), s, os.path.join(d, "mitsuba.png"), "--variant", a.variant],
        check=True, capture_output=True, text=True,
    ).stdout.strip().splitlines()[-1]
    with open(os.path.join(d, "mitsuba.json"), "w") as f:
        f.write(out + "\n")
    print(os.path.basename(d), out)
