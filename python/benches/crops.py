"""The binding's overhead per frame: the crops of every target from Python against the lazy
render of the same windows inside Rust (no arrays made), frame by frame, in one process.

    python python/benches/crops.py [SCENE] [--frames N] [--size PX]
"""

import argparse
import statistics
import time

import shaketrack as st


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene", nargs="?", default="scenes/default.toml")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--size", type=int, default=96)
    a = ap.parse_args()
    sim = st.Scene(a.scene).simulate()
    sim.crops(0, sim.target_windows(0, a.size))  # the renderer's one-time set-up
    py, native = [], []
    def from_python(k, w):
        start = time.perf_counter()
        crops = sim.crops(k, w)
        assert len(crops) == len(w)
        return time.perf_counter() - start

    for k in range(1, 1 + a.frames):
        w = sim.target_windows(k, a.size)
        # Both render frame k from nothing; the order alternates so that neither gains.
        if k % 2:
            native.append(sim._sim._render_seconds(k, w))
            py.append(from_python(k, w))
        else:
            py.append(from_python(k, w))
            native.append(sim._sim._render_seconds(k, w))
    mp, mn = statistics.median(py), statistics.median(native)
    diff = statistics.median(p - n for p, n in zip(py, native))
    print(f"{len(w)} crops of {a.size} x {a.size} px per frame, median of {a.frames} frames: "
          f"from Python {mp * 1e3:.2f} ms, lazy render alone {mn * 1e3:.2f} ms, "
          f"median difference {diff * 1e3:+.2f} ms ({diff / mn * 100:+.1f} %)")


if __name__ == "__main__":
    main()
