"""Your own tracker against the simulator's exact truth: OpenCV-Python on shaketrack's crops.

A practitioner's pipeline in a few dozen lines: corners of each checkerboard target found in the
reference frame (goodFeaturesToTrack + cornerSubPix), followed frame to frame with pyramidal
Lucas-Kanade and refined with cornerSubPix, ring targets found by HoughCircles in every frame,
the camera's pose per frame from the stationary
targets (solvePnP), each roof target's centre intersected with its roof plane. shaketrack renders
only the crops the tracker asks for and scores the result against the exact truth.

    python examples/python/opencv_tracker.py scenes/ci.toml --frames 300 --fail-above-mm 2

Copy it, replace `track_targets` with your tracker, keep the scoring.
"""

import argparse
import sys

import cv2
import numpy as np

import shaketrack as st

WIN = 96  # crop side, pixels: the target and the motion between two frames
LK = dict(winSize=(21, 21), maxLevel=2,
          criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))
SUBPIX = ((5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 40, 0.001))


def gray(crop):
    return cv2.cvtColor(crop, cv2.COLOR_RGB2GRAY)


def ring_centre(g):
    """The centre of the ring target in a crop: its outer circle by HoughCircles, then (twice)
    the centroid of the pixels darker than mid-contrast in a disc around it (the rings are
    symmetric about their centre), or None."""
    c = cv2.HoughCircles(cv2.GaussianBlur(g, (5, 5), 1.0), cv2.HOUGH_GRADIENT, dp=1,
                         minDist=2, param1=100, param2=15, minRadius=4, maxRadius=WIN // 2)
    if c is None:
        return None
    (x, y), r = c[0, :, :2].mean(axis=0), 1.5 * c[0, :, 2].max()
    yy, xx = np.mgrid[: g.shape[0], : g.shape[1]].astype(float)
    for _ in range(2):
        disc = (xx - x) ** 2 + (yy - y) ** 2 <= r * r
        lo, hi = np.percentile(g[disc], [5, 95])
        w = np.clip((lo + hi) / 2 - g, 0, None) * disc
        x, y = (w * xx).sum() / w.sum(), (w * yy).sum() / w.sum()
    return np.array([x, y])


def track_targets(sim, survey, frames):
    """Pixel centre of every target in each frame: {id: (frames, 2) array}."""
    targets = survey["stationary"] + survey["moving"]
    rings = {t["id"] for t in targets if t["type"] == "4"}  # Table 4's Type 4
    centre = {t["id"]: np.array(t["roi_px"], float) for t in targets}
    k0 = survey["video"]["reference_frame"]
    origin, points, prev = {}, {}, {}
    out = {t["id"]: [] for t in targets}
    for k in range(k0, k0 + frames):
        wins = {i: (int(c[0]) - WIN // 2, int(c[1]) - WIN // 2) for i, c in centre.items()}
        crops = sim.crops(k, [(x, y, WIN, WIN) for x, y in wins.values()])
        for (i, (x, y)), crop in zip(wins.items(), crops):
            g = gray(crop)
            if i in rings:
                c = ring_centre(g)
                if c is None:
                    raise RuntimeError(f"ring target {i} not found in frame {k}")
                centre[i] = c + [x, y]
                out[i].append(centre[i].copy())
                continue
            if k == k0:
                p = cv2.goodFeaturesToTrack(g, 16, 0.05, 4)
            else:
                shift = np.array(origin[i]) - np.array([x, y])  # prev crop -> this crop
                guess = (points[i] + shift).astype(np.float32)
                p, ok, _ = cv2.calcOpticalFlowPyrLK(prev[i], g, points[i], guess.copy(),
                                                    flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **LK)
                p = p[ok.ravel() == 1].reshape(-1, 1, 2)
            if p is None or len(p) < 4:
                raise RuntimeError(f"target {i} lost in frame {k}")
            p = cv2.cornerSubPix(g, p.astype(np.float32), *SUBPIX)
            origin[i], points[i], prev[i] = (x, y), p, g
            centre[i] = p.reshape(-1, 2).mean(axis=0) + [x, y]
            out[i].append(centre[i].copy())
    return {i: np.array(v) for i, v in out.items()}


def displacements(survey, pixels):
    """World X, Y displacement of each roof target from the reference frame (the roof plane
    Z = z0 intersected with the ray through the target's centre, pose by solvePnP)."""
    cam = survey["camera"]
    K = np.array([[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1.0]])
    d = cam["distortion"]
    dist = np.array([d[k] for k in ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")])
    fixed = [t for t in survey["stationary"] if t["id"] in pixels]
    world = np.array([t["world_m"] for t in fixed])
    n = len(next(iter(pixels.values())))
    moving = [t for t in survey["moving"] if t["id"] in pixels]
    xy = {t["id"]: np.zeros((n, 2)) for t in moving}
    for k in range(n):
        img = np.array([pixels[t["id"]][k] for t in fixed])
        _, rvec, tvec = cv2.solvePnP(world, img, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
        R = cv2.Rodrigues(rvec)[0]
        c = (-R.T @ tvec).ravel()
        for t in moving:
            u = cv2.undistortPoints(pixels[t["id"]][k].reshape(1, 1, 2), K, dist).ravel()
            ray = R.T @ np.array([u[0], u[1], 1.0])
            s = (t["z0_m"] - c[2]) / ray[2]
            xy[t["id"]][k] = (c + s * ray)[:2]
    k0 = survey["video"]["reference_frame"]
    rows = {"frame": [], "target": [], "x_m": [], "y_m": []}
    for i, v in xy.items():
        rows["frame"] += list(range(k0, k0 + n))
        rows["target"] += [i] * n
        rows["x_m"] += list(v[:, 0] - v[0, 0])
        rows["y_m"] += list(v[:, 1] - v[0, 1])
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene", nargs="?", default="scenes/ci.toml")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--fail-above-mm", type=float, default=None)
    ap.add_argument("--out", default=None, help="write the validation folder (report.html) here")
    a = ap.parse_args(argv)
    sim = st.Scene(a.scene).simulate()
    survey = sim.survey()  # what a user surveys: camera, stationary targets, ROIs
    rows = displacements(survey, track_targets(sim, survey, a.frames))
    metrics = st.score(rows, sim, out=a.out, fail_above_mm=a.fail_above_mm)
    s = metrics["summary"]["avg_rmse_exact_m"]
    print(f"{sim.scene.name}: {a.frames} frames, mean RMSE against the exact truth "
          f"X {s[0] * 1e3:.2f} Y {s[1] * 1e3:.2f} mm")
    for t in metrics["targets"]:
        print(f"  {t['target']:8} {t['direction']}  {t['exact']['value'] * 1e3:6.2f} mm")
    if a.fail_above_mm is not None:
        st.testing.assert_gate(metrics)
    return metrics


if __name__ == "__main__":
    try:
        main()
    except AssertionError as e:
        print(e, file=sys.stderr)
        sys.exit(3)
