"""shaketrack from Python: simulated shake-table tests with an exact truth, lazy frames as numpy
arrays, the built-in trackers, and the scoring of your own tracker's displacements.

    import shaketrack as st

    sim = st.Scene("scenes/ci.toml").simulate()
    truth = sim.targets()                      # exact truth, numpy arrays
    crop = sim.crop(0, 1800, 1000, 96, 96)     # uint8 (96, 96, 3), rendered lazily
    metrics = st.score(my_displacements, sim, fail_above_mm=1.0)
    st.testing.assert_gate(metrics)            # in a pytest test

Every call runs the same code as the command line (``scene check``, ``simulate``, ``track``,
``run``, ``validate``, ``study``): a result from Python is the CLI's result.
"""

from __future__ import annotations

import csv
import json
import os
import pathlib
import shutil
import tempfile
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Iterator, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._native import (
    SceneError,
    ScoreError,
    ShaketrackError,
    SurveyError,
    TrackError,
    __version__,
)

PathLike = Union[str, "os.PathLike[str]"]

__all__ = [
    "Scene",
    "Simulation",
    "TrackResult",
    "track",
    "score",
    "write_track_folder",
    "DISPLACEMENT_COLUMNS",
    "run_study",
    "testing",
    "ShaketrackError",
    "SceneError",
    "SurveyError",
    "TrackError",
    "ScoreError",
    "__version__",
]

#: The columns of a track folder's ``displacements.csv`` (what :func:`score` reads).
DISPLACEMENT_COLUMNS = ("frame", "time_s", "target", "x_m", "y_m", "status")


class Scene:
    """A scene file, loaded and checked as ``shaketrack scene check`` does.

    Raises :class:`SceneError` with the file, line and key of what is wrong.
    """

    def __init__(self, path: PathLike, seed: Optional[int] = None):
        self._scene = _native.Scene(os.fspath(path), seed)

    name = property(lambda self: self._scene.name, doc="The scene's name.")
    file = property(lambda self: pathlib.Path(self._scene.file), doc="The scene file.")
    seed = property(lambda self: self._scene.seed, doc="The seed of every random draw.")
    frame_count = property(lambda self: self._scene.frame_count, doc="Frames recorded.")
    frame_rate_hz = property(lambda self: self._scene.frame_rate_hz, doc="Frames per second.")
    start_time_s = property(
        lambda self: self._scene.start_time_s, doc="Exposure start of frame 0, s."
    )
    size = property(lambda self: self._scene.size, doc="(width, height) of a frame, pixels.")
    camera_matrix = property(
        lambda self: self._scene.camera_matrix, doc="The pinhole intrinsics, 3 x 3."
    )
    targets = property(
        lambda self: self._scene.targets,
        doc="The targets: dicts with id, mount, type, region and centre_m.",
    )

    def check(self) -> dict:
        """What ``scene check`` and ``run`` check before simulating; raises :class:`SceneError`.
        Returns the table input's peaks and strokes and the roof's peak response."""
        return self._scene.check()

    def simulate(self) -> "Simulation":
        """The exact truth of every frame, and the frames rendered lazily as they are asked for."""
        return Simulation(self._scene.simulate(), self)

    def __repr__(self) -> str:
        return repr(self._scene)


class Simulation:
    """A simulated test: the exact truth as numpy arrays and the frames as ``uint8`` arrays.

    Frames and crops are the bytes ``shaketrack simulate`` writes to its frame files; a crop renders
    only the tiles under it, and the tiles of the frame last asked for are kept for the next crop.
    """

    def __init__(self, native: Any, scene: Scene):
        self._sim = native
        self.scene = scene

    @property
    def target_ids(self) -> list:
        """The target ids, in the scene's order (the columns of the truth arrays)."""
        return self._sim.target_ids

    @property
    def frame_count(self) -> int:
        return self._sim.frame_count

    def targets(self, start: Optional[int] = None, stop: Optional[int] = None) -> dict:
        """Exact truth of every target over frames ``start:stop``: ``frame`` (n), ``target`` (m
        ids), ``time_s`` (n, m), ``centre_m`` (n, m, 3), ``displacement_m`` (n, m, 3) and ``pixel``
        (n, m, 2): the values of ``truth/targets.csv``, unrounded."""
        return self._sim.targets(start, stop)

    def camera(self, start: Optional[int] = None, stop: Optional[int] = None) -> dict:
        """The exact camera pose (``rvec``, ``tvec``: OpenCV's ``camera_from_world``; ``centre_m``)
        and the table's displacement (``table_m``) at each frame's middle row."""
        return self._sim.camera(start, stop)

    def accelerometers(self) -> dict:
        """The synthetic accelerometers: ``time_s`` (N), ``channels`` (C), ``data`` (N, C) m/s²."""
        return self._sim.accelerometers()

    def frame(self, k: int) -> np.ndarray:
        """Frame ``k``, ``uint8`` (height, width, 3) sRGB."""
        return self._sim.frame(k)

    def crop(self, k: int, x: int, y: int, w: int, h: int) -> np.ndarray:
        """The ``w`` x ``h`` window of frame ``k`` at column ``x``, row ``y``: ``uint8`` (h, w, 3)."""
        return self._sim.crop(k, x, y, w, h)

    def crops(self, k: int, windows: Iterable[Tuple[int, int, int, int]]) -> list:
        """Many windows ``(x, y, w, h)`` of frame ``k``, rendered in parallel."""
        return self._sim.crops(k, [tuple(int(v) for v in w) for w in windows])

    def target_windows(self, k: int, size: int = 64, mounts: Sequence[str] = ()) -> list:
        """Windows ``(x, y, size, size)`` centred on each target's true pixel position in frame
        ``k`` (all targets, or those of ``mounts``), in the order of :attr:`target_ids`."""
        t = self.targets(k, k + 1)
        keep = {d["id"] for d in self.scene.targets if not mounts or d["mount"] in mounts}
        half = size // 2
        return [
            (int(round(u)) - half, int(round(v)) - half, size, size)
            for i, (u, v) in zip(t["target"], t["pixel"][0])
            if i in keep
        ]

    def frames(self, start: int = 0, stop: Optional[int] = None, step: int = 1) -> Iterator:
        """``(k, frame)`` for frames ``start:stop:step``, rendered one at a time."""
        stop = self.frame_count if stop is None else stop
        for k in range(start, stop, step):
            yield k, self.frame(k)

    def write_truth(
        self, out: PathLike, start: Optional[int] = None, stop: Optional[int] = None,
        force: bool = False,
    ) -> pathlib.Path:
        """Writes ``out/truth/`` as ``simulate --truth-only`` does; returns the truth folder."""
        return pathlib.Path(self._sim.write_truth(os.fspath(out), start, stop, force))

    def survey(self) -> dict:
        """The survey a user would have made of the scene (``survey.toml``), parsed: camera,
        video, stationary and moving targets (needs Python 3.11's ``tomllib``, or ``tomli``)."""
        try:
            import tomllib
        except ImportError:  # Python < 3.11
            import tomli as tomllib
        return tomllib.loads(self._sim.survey_toml())

    def write_survey(self, path: PathLike) -> pathlib.Path:
        """Writes the survey a user would have made of the scene (``survey.toml``)."""
        return pathlib.Path(self._sim.write_survey(os.fspath(path)))

    def run(
        self, out: PathLike, methods: Sequence[str] = ("refined",), plane: str = "fixed",
        max_frames: Optional[int] = None, allow_missing: bool = False, force: bool = False,
        fail_above_mm: Optional[float] = None, progress: Optional[Callable] = None,
    ) -> dict:
        """The closed loop as ``shaketrack run``: returns each method's metrics by name. The roof
        model is the CLI's default, each target in its plane (``plane="fixed"``, the article's
        Eq. 8-9, exact for a roof that stays level); ``plane="rigid"`` fits the roof's 6-DoF
        motion (a rocking roof). ``fail_above_mm`` adds each method's gate verdict (``gate``; see
        :func:`testing.assert_gate`); every validation folder holds ``junit.xml``. ``progress``
        is called with ``(frames done, frames in all)`` after each frame (a tqdm bar's
        ``update``, a print)."""
        got = self._sim.run(
            os.fspath(out), list(methods), plane, max_frames, allow_missing, force, fail_above_mm,
            progress,
        )
        return {m: json.loads(j) for m, j in got}

    def __repr__(self) -> str:
        return repr(self._sim)


@dataclass
class TrackResult:
    """A track folder's displacements as arrays: ``x_m``, ``y_m`` and ``status`` are (frames,
    targets), NaN where not measured."""

    dir: Optional[pathlib.Path]
    frame: np.ndarray
    time_s: np.ndarray
    target: list
    x_m: np.ndarray
    y_m: np.ndarray
    status: np.ndarray
    summary: dict = field(default_factory=dict)

    def columns(self) -> dict:
        """The long columns of ``displacements.csv`` (for :func:`score` or a DataFrame)."""
        n, m = self.x_m.shape
        return {
            "frame": np.repeat(self.frame, m),
            "time_s": np.repeat(self.time_s, m),
            "target": np.tile(np.array(self.target, dtype=object), n),
            "x_m": self.x_m.reshape(-1),
            "y_m": self.y_m.reshape(-1),
            "status": self.status.reshape(-1),
        }

    @staticmethod
    def read(folder: PathLike) -> "TrackResult":
        """Reads a track folder (``displacements.csv``, ``summary.json``)."""
        folder = pathlib.Path(folder)
        with open(folder / "displacements.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        frames = sorted({int(r["frame"]) for r in rows})
        ids = list(dict.fromkeys(r["target"] for r in rows))  # in order of first appearance
        fi = {f: i for i, f in enumerate(frames)}
        ti = {t: j for j, t in enumerate(ids)}
        x = np.full((len(frames), len(ids)), np.nan)
        y = np.full_like(x, np.nan)
        st = np.full(x.shape, "missing", dtype=object)
        time = np.full(len(frames), np.nan)
        for r in rows:
            i, j = fi[int(r["frame"])], ti[r["target"]]
            x[i, j], y[i, j], st[i, j] = float(r["x_m"]), float(r["y_m"]), r["status"]
            time[i] = float(r["time_s"])
        summary = json.loads((folder / "summary.json").read_text())
        return TrackResult(folder, np.array(frames), time, ids, x, y, st, summary)


def _frame_iter(frames: Any) -> Any:
    if isinstance(frames, np.ndarray):
        if frames.ndim not in (3, 4):
            raise ValueError(
                f"frames: an array of shape {frames.shape}; expected (n, height, width) or "
                "(n, height, width, 3)"
            )
        return list(frames)
    return frames


def track(
    survey: PathLike,
    frames: Any = None,
    *,
    folder: Optional[PathLike] = None,
    video: Optional[PathLike] = None,
    out: Optional[PathLike] = None,
    method: str = "refined",
    plane: str = "fixed",
    first_frame: Optional[int] = None,
    frame_count: Optional[int] = None,
    allow_missing: bool = False,
    force: bool = False,
    progress: Optional[Callable] = None,
) -> TrackResult:
    """The built-in analysis, as ``shaketrack track``, on ``frames`` (an (n, h, w[, 3]) ``uint8``
    array or an iterable of frames, numbered from ``first_frame``, by default the survey's
    reference frame), or on an image ``folder`` or a ``video``, with a survey file. The track
    folder is written to ``out`` (kept) or to a temporary folder (removed after reading). The
    method defaults to the refined trackers (the CLI's ``--method`` defaults to the article's),
    the roof model to the CLI's (``plane="fixed"``; ``"rigid"`` for a rocking roof).
    ``progress(done, total)`` is called after each frame (``total`` 0 when not known)."""
    keep = out is not None
    tmp = None if keep else tempfile.mkdtemp(prefix="shaketrack-track-")
    dest = pathlib.Path(out) if keep else pathlib.Path(tmp) / "track"
    try:
        d = _native.track_frames(
            os.fspath(survey), os.fspath(dest),
            _frame_iter(frames) if frames is not None else None,
            None if folder is None else os.fspath(folder),
            None if video is None else os.fspath(video),
            method, plane, first_frame, frame_count, allow_missing, force, progress,
        )
        result = TrackResult.read(d)
        result.dir = pathlib.Path(d) if keep else None
        return result
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _as_columns(displacements: Any) -> dict:
    if isinstance(displacements, TrackResult):
        return displacements.columns()
    if hasattr(displacements, "to_dict") and hasattr(displacements, "columns"):
        # A pandas DataFrame.
        return {c: displacements[c].to_numpy() for c in displacements.columns}
    if isinstance(displacements, Mapping):
        return dict(displacements)
    raise TypeError(
        "displacements: expected a track folder, a TrackResult, a pandas DataFrame or a mapping "
        f"of the columns {', '.join(DISPLACEMENT_COLUMNS)}"
    )


def write_track_folder(
    displacements: Any, out: PathLike, frame_rate_hz: float, start_time_s: float = 0.0,
    reference_frame: Optional[int] = None, method: str = "user",
) -> pathlib.Path:
    """Writes a track folder ``validate`` reads from the columns of ``displacements.csv``
    (``frame``, ``target``, ``x_m``, ``y_m``; ``time_s`` defaults to ``start_time_s + frame /
    frame_rate_hz``, ``status`` to ``tracked`` where x and y are finite and ``lost:user``
    elsewhere). ``out`` must not exist."""
    cols = _as_columns(displacements)
    missing = [c for c in ("frame", "target", "x_m", "y_m") if c not in cols]
    if missing:
        raise ValueError(f"displacements: no column {', '.join(missing)}")
    frame = np.asarray(cols["frame"])
    n = len(frame)
    for c in cols:
        if len(cols[c]) != n:
            raise ValueError(f"displacements: column {c} has {len(cols[c])} rows, frame has {n}")
    if not np.issubdtype(frame.dtype, np.integer):
        if not np.all(np.isfinite(frame.astype(float))) or np.any(frame != np.round(frame)):
            raise ValueError("displacements: column frame must hold whole frame numbers")
        frame = frame.astype(np.int64)
    if n == 0:
        raise ValueError("displacements: no rows")
    if np.any(frame < 0):
        raise ValueError("displacements: column frame holds a negative frame number")
    x = np.asarray(cols["x_m"], dtype=float)
    y = np.asarray(cols["y_m"], dtype=float)
    target = [str(t) for t in cols["target"]]
    time = (
        np.asarray(cols["time_s"], dtype=float) if "time_s" in cols
        else start_time_s + frame / frame_rate_hz
    )
    if "status" in cols:
        status = [str(s) for s in cols["status"]]
    else:
        ok = np.isfinite(x) & np.isfinite(y)
        status = ["tracked" if o else "lost:user" for o in ok]
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=False)
    with open(out / "displacements.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(DISPLACEMENT_COLUMNS)
        for i in range(n):
            w.writerow([int(frame[i]), repr(float(time[i])), target[i], repr(float(x[i])),
                        repr(float(y[i])), status[i]])
    frames = sorted(set(int(k) for k in frame))
    with open(out / "camera.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["frame", "time_s", "rx", "ry", "rz", "tx_m", "ty_m", "tz_m"])
        for k in frames:
            w.writerow([k, repr(start_time_s + k / frame_rate_hz)] + ["nan"] * 6)
    ref = frames[0] if reference_frame is None else int(reference_frame)
    (out / "summary.json").write_text(
        json.dumps({"method": method, "reference_frame": ref, "frames": [frames[0], frames[-1]]})
    )
    return out


def score(
    displacements: Any,
    truth: Union["Simulation", PathLike],
    *,
    out: Optional[PathLike] = None,
    fail_above_mm: Optional[float] = None,
    reference_frame: Optional[int] = None,
    time_offset_s: float = 0.0,
    allow_mismatch: bool = False,
    force: bool = False,
) -> dict:
    """Scores displacements against the exact and the accelerometer-derived truth, as
    ``shaketrack validate``, and returns ``metrics.json`` as a dict (with ``gate``, the CI gate's
    verdict, when ``fail_above_mm`` is given; see :func:`testing.assert_gate`).

    ``displacements``: a track folder, a :class:`TrackResult`, a pandas DataFrame or a mapping of
    the columns of ``displacements.csv``. ``truth``: a :class:`Simulation`, or a truth folder
    (``truth/`` or the ``simulate`` output holding it). With ``out``, the validation folder
    (series, figures, ``report.html``, ``junit.xml``) is written there.
    """
    tmp = tempfile.mkdtemp(prefix="shaketrack-score-")
    try:
        if isinstance(displacements, (str, os.PathLike)):
            track_dir = pathlib.Path(displacements)
        else:
            if isinstance(truth, Simulation):
                rate, start = truth.scene.frame_rate_hz, truth.scene.start_time_s
            else:
                info = json.loads(_truth_json(pathlib.Path(truth)).read_text())
                rate, start = float(info["frame_rate_hz"]), float(info.get("start_time_s", 0.0))
            track_dir = write_track_folder(
                displacements, pathlib.Path(tmp) / "track", rate, start, reference_frame
            )
        if isinstance(truth, Simulation):
            # The truth of the frames scored: from frame 0 to the track's last frame.
            truth_dir = truth.write_truth(
                pathlib.Path(tmp) / "sim", 0, _last_frame(track_dir) + 1
            )
        else:
            truth_dir = pathlib.Path(truth)
        text = _native.score(
            os.fspath(track_dir), os.fspath(truth_dir),
            None if out is None else os.fspath(out),
            reference_frame, time_offset_s, allow_mismatch, fail_above_mm, force,
        )
        return json.loads(text)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _truth_json(folder: pathlib.Path) -> pathlib.Path:
    for p in (folder / "truth.json", folder / "truth" / "truth.json"):
        if p.exists():
            return p
    raise ScoreError(f"{folder}: no truth.json (expected a truth folder or a simulate output)")


def _last_frame(track_dir: pathlib.Path) -> int:
    last = 0
    with open(track_dir / "displacements.csv", newline="") as f:
        for r in csv.DictReader(f):
            last = max(last, int(r["frame"]))
    return last


def run_study(
    file: PathLike, out: PathLike, shard: str = "0/1", jobs: int = 1,
    max_frames: Optional[int] = None, rerun: bool = False,
) -> dict:
    """Runs shard ``I/N`` (``I`` from 0, a Slurm array task id) of a study file into ``out`` and aggregates, as ``shaketrack study``;
    returns the summary with ``failed`` (the failed runs' messages)."""
    text, failed = _native.run_study(
        os.fspath(file), os.fspath(out), shard, jobs, max_frames, rerun
    )
    summary = json.loads(text)
    summary["failed"] = failed
    return summary


from . import testing  # noqa: E402
