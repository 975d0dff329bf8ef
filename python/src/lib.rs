//! The Python extension module `shaketrack._native`: scenes, the exact truth, lazy frames, the
//! analysis and the scoring of the `shaketrack` crate, with numpy arrays in and out.
//!
//! Every entry point calls the same library functions as the command line (`Scene::load` and
//! `check_analysable` as `scene check`, `write_truth` and the renderer with
//! `written_frame_options` as `simulate`, `pipeline::track` as `track`, `run_scene` as `run`,
//! `validate` and `render_validation` as `validate`, `run_study` and `aggregate` as `study`), so
//! a result from Python is the result the CLI gives. Long work (simulating, rendering, tracking,
//! scoring) runs with the interpreter detached, so other Python threads go on. The pure-Python
//! layer (`python/shaketrack/`) adds the pandas conversions, the frame iterator and the pytest
//! assertions on top of this module.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use shaketrack::imgproc::{GrayConversion, ImageF32, gray_from_rgb8};
use shaketrack::motion::truth::{TRUTH_DIR, Truth, write_truth};
use shaketrack::pipeline::closed_loop::{check_analysable, method_name};
use shaketrack::pipeline::output::check_out;
use shaketrack::pipeline::{
    AnalysisOptions, FrameSource, ImageFolder, RunOptions, SourceError, StagedDir, TrackOptions,
    Video, run_scene, track,
};
use shaketrack::reconstruct::PlaneMode;
use shaketrack::render::{Frame, Renderer, scene_renderer, written_frame_options};
use shaketrack::scene::Scene;
use shaketrack::survey::{Survey, survey_from_scene};
use shaketrack::track::Method;
use shaketrack::validate::{
    self, Gate, JUNIT_FILE, Thresholds, TrackOutput as ScoredTrack, TruthFolder, ValidateOptions,
    report_only, write_junit,
};

create_exception!(
    _native,
    ShaketrackError,
    PyException,
    "An error of shaketrack; the message names the file, line, key, frame or target."
);
create_exception!(
    _native,
    SceneError,
    ShaketrackError,
    "A scene file that cannot be loaded or is not analysable (the message of `scene check`)."
);
create_exception!(
    _native,
    SurveyError,
    ShaketrackError,
    "A survey file that cannot be read."
);
create_exception!(
    _native,
    TrackError,
    ShaketrackError,
    "The analysis could not run on the frames given."
);
create_exception!(
    _native,
    ScoreError,
    ShaketrackError,
    "A measurement or truth that cannot be scored."
);

/// An error and its causes on one line, as the command line prints them (`a: b: c`).
fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        let m = c.to_string();
        if !s.contains(&m) {
            s.push_str(": ");
            s.push_str(&m);
        }
        cur = c.source();
    }
    s
}

/// Maps a library error to the Python exception class `E`.
fn err<E: pyo3::PyTypeInfo>(e: impl std::error::Error + 'static) -> PyErr {
    PyErr::new::<E, _>(chain(&e))
}

/// Parses a method name.
fn parse_method(name: &str) -> PyResult<Method> {
    match name {
        "refined" => Ok(Method::Refined),
        "article" => Ok(Method::Article),
        _ => Err(PyValueError::new_err(format!(
            "method {name:?}: expected \"refined\" or \"article\""
        ))),
    }
}

/// Parses a roof model name.
fn parse_plane(name: &str) -> PyResult<PlaneMode> {
    match name {
        "rigid" => Ok(PlaneMode::Rigid),
        "fixed" => Ok(PlaneMode::Fixed),
        _ => Err(PyValueError::new_err(format!(
            "plane {name:?}: expected \"rigid\" or \"fixed\""
        ))),
    }
}

/// A Python callable told `(done, total)` after each frame of long work (`total` 0 when the
/// number of frames is not known in advance), as the CLI's progress bar is. An exception it
/// raises is kept and raised when the work has finished (what was written stays).
struct Progress {
    callback: Option<Py<PyAny>>,
    total: usize,
    done: usize,
    error: Option<PyErr>,
}

impl Progress {
    fn new(callback: Option<Py<PyAny>>, total: usize) -> Progress {
        Progress {
            callback,
            total,
            done: 0,
            error: None,
        }
    }

    fn tick(&mut self) {
        self.done += 1;
        if let (Some(cb), None) = (&self.callback, &self.error) {
            let (done, total) = (self.done, self.total);
            if let Err(e) = Python::attach(|py| cb.call1(py, (done, total)).map(drop)) {
                self.error = Some(e);
            }
        }
    }

    fn finish(self) -> PyResult<()> {
        self.error.map_or(Ok(()), Err)
    }
}

/// A scene file, loaded and checked as `shaketrack scene check` loads it.
#[pyclass(name = "Scene", module = "shaketrack._native", frozen)]
struct PyScene {
    scene: Arc<Scene>,
}

#[pymethods]
impl PyScene {
    /// Loads `path` (TOML); `seed` overrides the scene's seed. Raises `SceneError` with the
    /// file, line and key of what is wrong.
    #[new]
    #[pyo3(signature = (path, seed=None))]
    fn new(py: Python<'_>, path: PathBuf, seed: Option<u64>) -> PyResult<Self> {
        let mut scene = py
            .detach(|| Scene::load(&path))
            .map_err(err::<SceneError>)?;
        if let Some(s) = seed {
            scene.seed = s;
        }
        Ok(PyScene {
            scene: Arc::new(scene),
        })
    }

    /// The scene's name.
    #[getter]
    fn name(&self) -> String {
        self.scene.name.clone()
    }

    /// The scene file.
    #[getter]
    fn file(&self) -> PathBuf {
        self.scene.file.clone()
    }

    /// The seed of every random draw.
    #[getter]
    fn seed(&self) -> u64 {
        self.scene.seed
    }

    /// Frames in the recording.
    #[getter]
    fn frame_count(&self) -> usize {
        self.scene.frame_count()
    }

    /// Frames per second.
    #[getter]
    fn frame_rate_hz(&self) -> f64 {
        self.scene.camera.frame_rate_hz
    }

    /// Exposure start of frame 0, s (the time stamps of a track folder are `start + k / rate`).
    #[getter]
    fn start_time_s(&self) -> f64 {
        self.scene.camera.start_time_s
    }

    /// Frame width and height, pixels.
    #[getter]
    fn size(&self) -> (u32, u32) {
        let c = &self.scene.camera.camera;
        (c.width, c.height)
    }

    /// The camera's pinhole intrinsics as a 3 x 3 matrix.
    #[getter]
    fn camera_matrix<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let c = &self.scene.camera.camera;
        let k = [[c.fx, 0.0, c.cx], [0.0, c.fy, c.cy], [0.0, 0.0, 1.0]];
        Array2::from_shape_fn((3, 3), |(i, j)| k[i][j]).into_pyarray(py)
    }

    /// The targets, in the scene's order: a list of dicts with `id`, `mount` (`ground`,
    /// `tower`, `roof`), `type` (`Type 3_R`, ...), `region` (roof targets) and `centre_m` (the
    /// target's centre in the world at rest).
    #[getter]
    fn targets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for t in &self.scene.targets {
            let d = PyDict::new(py);
            d.set_item("id", &t.id)?;
            d.set_item("mount", t.mount.name())?;
            d.set_item("type", t.type_label())?;
            d.set_item("region", t.region)?;
            let c = t.centre_in_world;
            d.set_item("centre_m", (c.x, c.y, c.z))?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// What `run` and `scene check` check before simulating (enough stationary targets, the
    /// table's strokes); raises `SceneError` with the same message. Returns what `scene check`
    /// reports of the table input as played (peak acceleration in g and stroke in m per axis,
    /// the high-pass corners in Hz) and of the roof's response (peak displacement in m and
    /// acceleration in g, X and Y).
    fn check<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let scene = self.scene.clone();
        let truth = py
            .detach(move || -> Result<Truth, String> {
                check_analysable(&scene).map_err(|e| chain(&e))?;
                Truth::from_scene(&scene).map_err(|e| chain(&e))
            })
            .map_err(SceneError::new_err)?;
        let t = &truth.table;
        let g = shaketrack::motion::building::STANDARD_GRAVITY;
        let d = PyDict::new(py);
        d.set_item(
            "table_peak_acceleration_g",
            t.peak_acc_m_s2.map(|a| a / g).to_vec(),
        )?;
        d.set_item("table_peak_stroke_m", t.peak_stroke_m.to_vec())?;
        d.set_item("table_highpass_hz", t.highpass_hz.to_vec())?;
        d.set_item(
            "roof_peak_displacement_m",
            truth.peak_roof_displacement().to_vec(),
        )?;
        d.set_item(
            "roof_peak_acceleration_g",
            truth.peak_roof_acceleration_g().to_vec(),
        )?;
        Ok(d)
    }

    /// Simulates the scene: the exact truth of every frame and the accelerometers, and a lazy
    /// renderer of its frames (nothing is rendered until a frame or crop is asked for).
    fn simulate(&self, py: Python<'_>) -> PyResult<Simulation> {
        let scene = self.scene.clone();
        let truth = py
            .detach(move || Truth::from_scene(&scene))
            .map_err(err::<SceneError>)?;
        Ok(Simulation {
            scene: self.scene.clone(),
            truth: Arc::new(truth),
            renderer: Mutex::new(None),
            frame: Mutex::new(None),
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene({:?}, {} targets, {} frames at {:.2} fps, seed {})",
            self.scene.name,
            self.scene.targets.len(),
            self.scene.frame_count(),
            self.scene.camera.frame_rate_hz,
            self.scene.seed
        )
    }
}

/// A simulated scene: its exact truth and its frames, rendered lazily as `simulate` renders them
/// (the same pixels as the CLI's frame files).
#[pyclass(module = "shaketrack._native", frozen)]
struct Simulation {
    scene: Arc<Scene>,
    truth: Arc<Truth>,
    renderer: Mutex<Option<Arc<Renderer>>>,
    /// The frame last asked for, with its rendered tiles (crops of one frame share them).
    frame: Mutex<Option<Arc<Frame>>>,
}

impl Simulation {
    /// Frames `start..stop` of the recording, checked.
    fn frames(
        &self,
        start: Option<usize>,
        stop: Option<usize>,
    ) -> PyResult<std::ops::Range<usize>> {
        let n = self.scene.frame_count();
        let (a, b) = (start.unwrap_or(0), stop.unwrap_or(n));
        if a > b || b > n {
            return Err(PyValueError::new_err(format!(
                "frames {a}..{b}: the scene has frames 0..{n}"
            )));
        }
        Ok(a..b)
    }

    fn renderer(&self) -> PyResult<Arc<Renderer>> {
        let mut r = self.renderer.lock().expect("renderer lock");
        if let Some(r) = r.as_ref() {
            return Ok(r.clone());
        }
        let made = scene_renderer(
            &self.scene,
            self.truth.clone(),
            written_frame_options(&self.scene),
        )
        .map_err(err::<SceneError>)?;
        let made = Arc::new(made);
        *r = Some(made.clone());
        Ok(made)
    }

    /// Frame `k`, reusing the tiles already rendered when it is the frame last asked for.
    fn frame_of(&self, k: usize) -> PyResult<Arc<Frame>> {
        let n = self.scene.frame_count();
        if k >= n {
            return Err(PyValueError::new_err(format!(
                "frame {k}: the scene has frames 0..{n}"
            )));
        }
        let renderer = self.renderer()?;
        let mut f = self.frame.lock().expect("frame lock");
        if let Some(fr) = f.as_ref()
            && fr.index() == k as u64
        {
            return Ok(fr.clone());
        }
        let fr = Arc::new(Frame::new(renderer, k as u64));
        *f = Some(fr.clone());
        Ok(fr)
    }
}

/// Checks a crop window against the frame and the tool's bounds.
fn check_window(sim: &Simulation, w: usize, h: usize) -> PyResult<()> {
    let c = &sim.scene.camera.camera;
    if w == 0 || h == 0 || w > c.width as usize || h > c.height as usize {
        return Err(PyValueError::new_err(format!(
            "crop of {w} x {h} px: expected 1 to {} x {} px (the frame's size)",
            c.width, c.height
        )));
    }
    Ok(())
}

fn rgb_array(py: Python<'_>, w: usize, h: usize, px: Vec<[u8; 3]>) -> Bound<'_, PyArray3<u8>> {
    // The renderer's buffer becomes the array's, without a copy.
    Array3::from_shape_vec((h, w, 3), px.into_flattened())
        .expect("h x w x 3 bytes")
        .into_pyarray(py)
}

#[pymethods]
impl Simulation {
    /// The scene's target ids, in order.
    #[getter]
    fn target_ids(&self) -> Vec<String> {
        self.scene.targets.iter().map(|t| t.id.clone()).collect()
    }

    /// Frames in the recording.
    #[getter]
    fn frame_count(&self) -> usize {
        self.scene.frame_count()
    }

    /// The exact truth of every target over frames `start..stop` (all by default), as
    /// `targets.csv` holds it, unrounded: `frame` (n), `time_s` (n, m: each target's exposure
    /// instant), `centre_m` (n, m, 3: its centre in the world), `displacement_m` (n, m, 3: from
    /// rest) and `pixel` (n, m, 2: where its centre projects at that instant), for the m targets
    /// of `target_ids`.
    #[pyo3(signature = (start=None, stop=None))]
    fn targets<'py>(
        &self,
        py: Python<'py>,
        start: Option<usize>,
        stop: Option<usize>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let range = self.frames(start, stop)?;
        let (n, m) = (range.len(), self.scene.targets.len());
        let truth = self.truth.clone();
        let frames: Vec<i64> = range.clone().map(|k| k as i64).collect();
        let rows = py.detach(move || {
            range
                .into_par_iter()
                .map(|k| {
                    (0..m)
                        .map(|i| truth.target_in_frame(i, k))
                        .collect::<Vec<_>>()
                })
                .collect::<Vec<_>>()
        });
        let mut time = Array2::<f64>::zeros((n, m));
        let mut centre = Array3::<f64>::zeros((n, m, 3));
        let mut disp = Array3::<f64>::zeros((n, m, 3));
        let mut pixel = Array3::<f64>::zeros((n, m, 2));
        for (a, row) in rows.iter().enumerate() {
            for (i, t) in row.iter().enumerate() {
                time[[a, i]] = t.time_s;
                let (c, d) = (t.centre_in_world, t.displacement);
                for (j, (cv, dv)) in [(c.x, d.x), (c.y, d.y), (c.z, d.z)].into_iter().enumerate() {
                    centre[[a, i, j]] = cv;
                    disp[[a, i, j]] = dv;
                }
                pixel[[a, i, 0]] = t.pixel.x;
                pixel[[a, i, 1]] = t.pixel.y;
            }
        }
        let d = PyDict::new(py);
        d.set_item("frame", Array1::from(frames).into_pyarray(py))?;
        d.set_item("target", self.target_ids())?;
        d.set_item("time_s", time.into_pyarray(py))?;
        d.set_item("centre_m", centre.into_pyarray(py))?;
        d.set_item("displacement_m", disp.into_pyarray(py))?;
        d.set_item("pixel", pixel.into_pyarray(py))?;
        Ok(d)
    }

    /// The camera's exact pose over frames `start..stop`, at each frame's middle row, as
    /// `camera.csv` holds it: `frame`, `time_s`, `rvec` (n, 3: `camera_from_world` as an
    /// axis-angle vector, OpenCV's convention), `tvec` (n, 3, m) and `centre_m` (n, 3); and the
    /// table's displacement at the same instants, `table_m` (n, 3), as `table.csv`.
    #[pyo3(signature = (start=None, stop=None))]
    fn camera<'py>(
        &self,
        py: Python<'py>,
        start: Option<usize>,
        stop: Option<usize>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let range = self.frames(start, stop)?;
        let n = range.len();
        let h = f64::from(self.scene.camera.camera.height);
        let (mut frame, mut time) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let mut rvec = Array2::<f64>::zeros((n, 3));
        let mut tvec = Array2::<f64>::zeros((n, 3));
        let mut centre = Array2::<f64>::zeros((n, 3));
        let mut table = Array2::<f64>::zeros((n, 3));
        for (a, k) in range.enumerate() {
            let tc = self.truth.row_time(k, (h - 1.0) / 2.0);
            let pose = self.truth.camera_from_world(tc);
            let (r, c, t) = (pose.axis_angle(), pose.centre(), pose.translation);
            let s = self.truth.table.at(self.truth.motion_time(tc));
            frame.push(k as i64);
            time.push(tc);
            for j in 0..3 {
                rvec[[a, j]] = r[j];
                tvec[[a, j]] = t[j];
                centre[[a, j]] = c[j];
                table[[a, j]] = s.disp[j];
            }
        }
        let d = PyDict::new(py);
        d.set_item("frame", Array1::from(frame).into_pyarray(py))?;
        d.set_item("time_s", Array1::from(time).into_pyarray(py))?;
        d.set_item("rvec", rvec.into_pyarray(py))?;
        d.set_item("tvec", tvec.into_pyarray(py))?;
        d.set_item("centre_m", centre.into_pyarray(py))?;
        d.set_item("table_m", table.into_pyarray(py))?;
        Ok(d)
    }

    /// The synthetic accelerometers as `accelerometers.csv` holds them: `time_s` (N), `channels`
    /// (C names), `data` (N, C, m/s²) and `sample_rate_hz`.
    fn accelerometers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let acc = &self.truth.accelerometers;
        let n = acc.channels.first().map_or(0, |c| c.samples.len());
        let c = acc.channels.len();
        let time = Array1::from_shape_fn(n, |i| acc.start_time + i as f64 / acc.sample_rate);
        let data = Array2::from_shape_fn((n, c), |(i, j)| acc.channels[j].samples[i]);
        let d = PyDict::new(py);
        d.set_item("time_s", time.into_pyarray(py))?;
        let names: Vec<&str> = acc.channels.iter().map(|c| c.channel.as_str()).collect();
        d.set_item("channels", names)?;
        d.set_item("data", data.into_pyarray(py))?;
        d.set_item("sample_rate_hz", acc.sample_rate)?;
        Ok(d)
    }

    /// Frame `k` as a `uint8` array (height, width, 3), sRGB: the pixels `simulate` writes.
    fn frame<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let f = self.frame_of(k)?;
        let img = py.detach(move || f.rgb8());
        let (w, h) = (img.width() as usize, img.height() as usize);
        Ok(Array3::from_shape_vec((h, w, 3), img.into_raw())
            .expect("h x w x 3 bytes")
            .into_pyarray(py))
    }

    /// The window of frame `k` at column `x`, row `y`, `w` x `h` pixels, as a `uint8` array
    /// (h, w, 3): only the tiles under it are rendered (and kept for the next crop of the same
    /// frame). The same bytes as those pixels of `frame(k)` and of the CLI's frame file; the
    /// border is replicated outside the frame.
    fn crop<'py>(
        &self,
        py: Python<'py>,
        k: usize,
        x: isize,
        y: isize,
        w: usize,
        h: usize,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        check_window(self, w, h)?;
        let f = self.frame_of(k)?;
        let px = py.detach(move || f.crop_rgb(x, y, w, h));
        Ok(rgb_array(py, w, h, px))
    }

    /// [`Simulation::crop`] of many windows `(x, y, w, h)` of frame `k`, rendered in parallel: a
    /// list of `uint8` arrays.
    fn crops<'py>(
        &self,
        py: Python<'py>,
        k: usize,
        windows: Vec<(isize, isize, usize, usize)>,
    ) -> PyResult<Vec<Bound<'py, PyArray3<u8>>>> {
        for &(_, _, w, h) in &windows {
            check_window(self, w, h)?;
        }
        let f = self.frame_of(k)?;
        let wins = windows.clone();
        let all = py.detach(move || {
            wins.par_iter()
                .map(|&(x, y, w, h)| f.crop_rgb(x, y, w, h))
                .collect::<Vec<_>>()
        });
        Ok(all
            .into_iter()
            .zip(windows)
            .map(|(px, (_, _, w, h))| rgb_array(py, w, h, px))
            .collect())
    }

    /// Renders the windows of frame `k` in a frame of its own, without making arrays, and
    /// returns the seconds it took: the lazy render alone, to measure the binding's overhead
    /// against.
    fn _render_seconds(
        &self,
        py: Python<'_>,
        k: usize,
        windows: Vec<(isize, isize, usize, usize)>,
    ) -> PyResult<f64> {
        let renderer = self.renderer()?;
        if k >= self.scene.frame_count() {
            return Err(PyValueError::new_err(format!(
                "frame {k} is out of the scene"
            )));
        }
        Ok(py.detach(move || {
            let start = std::time::Instant::now();
            let f = Frame::new(renderer, k as u64);
            let sums: Vec<u64> = windows
                .par_iter()
                .map(|&(x, y, w, h)| f.crop_rgb(x, y, w, h).iter().map(|p| u64::from(p[0])).sum())
                .collect();
            std::hint::black_box(sums);
            start.elapsed().as_secs_f64()
        }))
    }

    /// Writes the truth folder of frames `start..stop` into `out` (created; an existing folder
    /// is refused unless it is an earlier shaketrack output and `force` is set), as `simulate
    /// --truth-only` writes `truth/`.
    #[pyo3(signature = (out, start=None, stop=None, force=false))]
    fn write_truth(
        &self,
        py: Python<'_>,
        out: PathBuf,
        start: Option<usize>,
        stop: Option<usize>,
        force: bool,
    ) -> PyResult<PathBuf> {
        let range = self.frames(start, stop)?;
        let truth = self.truth.clone();
        let scene_file = self.scene.file.clone();
        py.detach(move || -> Result<PathBuf, String> {
            check_out(&out, &[scene_file.as_path()], force).map_err(|e| chain(&e))?;
            let staged = StagedDir::new_kind(&out, "simulate").map_err(|e| chain(&e))?;
            let dir = staged.path().join(TRUTH_DIR);
            std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            write_truth(&truth, &dir, range, || {})
                .map_err(|e| format!("writing the truth into {}: {e}", out.display()))?;
            let dest = staged.commit().map_err(|e| chain(&e))?;
            Ok(dest.join(TRUTH_DIR))
        })
        .map_err(ShaketrackError::new_err)
    }

    /// The survey a user would have made of the scene, as the TOML text of `survey.toml`.
    fn survey_toml(&self, py: Python<'_>) -> PyResult<String> {
        let (scene, truth) = (self.scene.clone(), self.truth.clone());
        py.detach(move || -> Result<String, String> {
            let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
            let path = dir.path().join("survey.toml");
            survey_from_scene(&scene, &truth)
                .write(&path)
                .map_err(|e| chain(&e))?;
            std::fs::read_to_string(&path).map_err(|e| e.to_string())
        })
        .map_err(ShaketrackError::new_err)
    }

    /// Writes the survey a user would have made of the scene (what `simulate` writes as
    /// `survey.toml`) to the file `path`, which must not exist.
    fn write_survey(&self, py: Python<'_>, path: PathBuf) -> PyResult<PathBuf> {
        if path.exists() {
            return Err(ShaketrackError::new_err(format!(
                "{}: exists (a survey is never written over a file)",
                path.display()
            )));
        }
        let (scene, truth) = (self.scene.clone(), self.truth.clone());
        py.detach(move || survey_from_scene(&scene, &truth).write(&path).map(|_| path))
            .map_err(err::<SurveyError>)
    }

    /// The closed loop, as `shaketrack run`: renders lazily, tracks with each method, scores,
    /// and writes the folder `out`. Returns each method's `metrics.json` as a JSON string, by
    /// method name, with the gate's verdict (`gate`) when `fail_above_mm` is given.
    #[pyo3(signature = (out, methods=vec!["refined".to_string()], plane="fixed", max_frames=None, allow_missing=false, force=false, fail_above_mm=None, progress=None))]
    #[allow(clippy::too_many_arguments)]
    fn run(
        &self,
        py: Python<'_>,
        out: PathBuf,
        methods: Vec<String>,
        plane: &str,
        max_frames: Option<usize>,
        allow_missing: bool,
        force: bool,
        fail_above_mm: Option<f64>,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Vec<(String, String)>> {
        let gated = fail_above_mm.is_some();
        let total = self
            .scene
            .frame_count()
            .min(max_frames.unwrap_or(usize::MAX));
        let mut progress = Progress::new(progress, total);
        let all = fail_above_mm
            .map(Gate::new)
            .transpose()
            .map_err(|e| PyValueError::new_err(chain(&e)))?;
        let options = RunOptions {
            gates: Thresholds {
                all,
                ..Thresholds::default()
            },
            methods: methods
                .iter()
                .map(|m| parse_method(m))
                .collect::<PyResult<_>>()?,
            plane: parse_plane(plane)?,
            max_frames,
            allow_missing,
        };
        let scene = self.scene.clone();
        let p = &mut progress;
        let got = py
            .detach(move || -> Result<Vec<(String, String)>, String> {
                check_out(&out, &[scene.file.as_path()], force).map_err(|e| chain(&e))?;
                let r =
                    run_scene(&scene, &out, &options, |_, _| p.tick()).map_err(|e| chain(&e))?;
                r.budgets
                    .iter()
                    .zip(&r.validations)
                    .zip(&r.gates)
                    .map(|(((m, _), v), g)| {
                        let mut json = serde_json::to_value(v).map_err(|e| e.to_string())?;
                        if let (true, Some(obj)) = (gated, json.as_object_mut()) {
                            obj.insert(
                                "gate".into(),
                                serde_json::to_value(g).map_err(|e| e.to_string())?,
                            );
                        }
                        Ok((method_name(*m).to_string(), json.to_string()))
                    })
                    .collect()
            })
            .map_err(ShaketrackError::new_err)?;
        progress.finish()?;
        Ok(got)
    }

    fn __repr__(&self) -> String {
        format!(
            "Simulation({:?}, {} frames, peak roof displacement X {:.3} Y {:.3} m)",
            self.scene.name,
            self.scene.frame_count(),
            self.truth.peak_roof_displacement()[0],
            self.truth.peak_roof_displacement()[1]
        )
    }
}

/// Frames handed over from Python one at a time: each item of `frames` is a `uint8` array
/// (height, width) or (height, width, 3), made gray as an image file's pixels are
/// (`load_gray`, MATLAB's `rgb2gray`), numbered from `first`.
struct PyFrames {
    iter: Py<PyAny>,
    next_index: usize,
    size: (usize, usize),
    len: Option<usize>,
    /// The first frame, already taken to learn the size.
    first: Option<ImageF32>,
}

fn gray_of(obj: &Bound<'_, PyAny>, index: usize) -> PyResult<ImageF32> {
    let a: PyReadonlyArrayDyn<u8> = obj.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "frame {index}: expected a uint8 numpy array of (height, width) or (height, width, 3)"
        ))
    })?;
    let shape = a.shape().to_vec();
    let view = a.as_array();
    let (h, w) = match shape.as_slice() {
        [h, w] | [h, w, 3] => (*h, *w),
        _ => {
            return Err(PyValueError::new_err(format!(
                "frame {index}: shape {shape:?}, expected (height, width) or (height, width, 3)"
            )));
        }
    };
    let limit = shaketrack::limits::MAX_IMAGE_SIDE as usize;
    if w == 0 || h == 0 || w > limit || h > limit {
        return Err(PyValueError::new_err(format!(
            "frame {index}: {w} x {h} px is outside 1 to {limit} px"
        )));
    }
    let bytes: Vec<u8> = view.iter().copied().collect();
    if shape.len() == 2 {
        let data = bytes.iter().map(|&v| f32::from(v) / 255.0).collect();
        Ok(ImageF32::from_vec(w, h, data).expect("w x h values"))
    } else {
        Ok(gray_from_rgb8(w, h, &bytes, GrayConversion::Rec601Gamma).expect("w x h x 3 bytes"))
    }
}

impl FrameSource for PyFrames {
    type Frame = ImageF32;
    fn size(&self) -> (usize, usize) {
        self.size
    }
    fn len_hint(&self) -> Option<usize> {
        self.len
    }
    fn next_frame(&mut self) -> Result<Option<(usize, ImageF32)>, SourceError> {
        let k = self.next_index;
        let image = match self.first.take() {
            Some(f) => f,
            None => {
                let got = Python::attach(|py| -> PyResult<Option<ImageF32>> {
                    let it = self.iter.bind(py);
                    match it.call_method0("__next__") {
                        Ok(obj) => gray_of(&obj, k).map(Some),
                        Err(e) if e.is_instance_of::<pyo3::exceptions::PyStopIteration>(py) => {
                            Ok(None)
                        }
                        Err(e) => Err(e),
                    }
                });
                match got {
                    Ok(Some(f)) => f,
                    Ok(None) => return Ok(None),
                    Err(e) => {
                        return Err(SourceError::Corrupt {
                            frame: k,
                            path: "the frames given from Python".into(),
                            message: e.to_string(),
                        });
                    }
                }
            }
        };
        if (image.width(), image.height()) != self.size {
            return Err(SourceError::SizeMismatch {
                frame: k,
                path: "the frames given from Python".into(),
                width: image.width(),
                height: image.height(),
                expected_width: self.size.0,
                expected_height: self.size.1,
            });
        }
        self.next_index += 1;
        Ok(Some((k, image)))
    }
}

/// The analysis, as `shaketrack track`: frames from an iterable of `uint8` arrays (numbered from
/// `first_frame`, by default the survey's reference frame), or a folder of images (`folder`) or
/// a video (`video`), and a survey file. Writes the track folder `out` (a temporary folder when
/// `None`) and returns its path.
#[pyfunction]
#[pyo3(signature = (survey, out, frames=None, folder=None, video=None, method="refined", plane="fixed", first_frame=None, frame_count=None, allow_missing=false, force=false, progress=None))]
#[allow(clippy::too_many_arguments)]
fn track_frames(
    py: Python<'_>,
    survey: PathBuf,
    out: PathBuf,
    frames: Option<Bound<'_, PyAny>>,
    folder: Option<PathBuf>,
    video: Option<PathBuf>,
    method: &str,
    plane: &str,
    first_frame: Option<usize>,
    frame_count: Option<usize>,
    allow_missing: bool,
    force: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<PathBuf> {
    let method = parse_method(method)?;
    let plane = parse_plane(plane)?;
    let s = py
        .detach(|| Survey::read(&survey))
        .map_err(err::<SurveyError>)?;
    let options = TrackOptions {
        analysis: AnalysisOptions {
            allow_missing,
            ..AnalysisOptions::new(method, plane)
        },
        survey_path: survey.clone(),
        roi_size_px: 51,
    };
    let mut inputs: Vec<PathBuf> = vec![survey.clone()];
    inputs.extend(folder.iter().cloned());
    inputs.extend(video.iter().cloned());
    let input_refs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    check_out(&out, &input_refs, force).map_err(|e| TrackError::new_err(chain(&e)))?;
    let start = first_frame.unwrap_or(s.reference_frame);
    let range = start..frame_count.map_or(usize::MAX, |n| start.saturating_add(n));
    match (frames, folder, video) {
        (Some(frames), None, None) => {
            let iter = frames.try_iter().map_err(|_| {
                PyValueError::new_err("frames: expected an iterable of uint8 arrays")
            })?;
            let len = frames.len().ok();
            let mut iter = iter.into_any().unbind();
            let first_obj = iter.bind(py).call_method0("__next__").map_err(|e| {
                if e.is_instance_of::<pyo3::exceptions::PyStopIteration>(py) {
                    TrackError::new_err("frames: no frames given")
                } else {
                    e
                }
            })?;
            let first = gray_of(&first_obj, start)?;
            let size = (first.width(), first.height());
            let mut src = PyFrames {
                iter: std::mem::replace(&mut iter, py.None()),
                next_index: start,
                size,
                len,
                first: Some(first),
            };
            if let Some(n) = frame_count {
                src.len = Some(src.len.map_or(n, |l| l.min(n)));
            }
            let limited = Limited {
                inner: src,
                left: frame_count.unwrap_or(usize::MAX),
            };
            track_source(py, move || Ok(limited), &s, &options, &out, progress)
        }
        (None, Some(dir), None) => {
            let open = move || {
                ImageFolder::open(&dir, Some(range))
                    .map_err(|e| format!("opening the frames in {}: {}", dir.display(), chain(&e)))
            };
            track_source(py, open, &s, &options, &out, progress)
        }
        (None, None, Some(file)) => {
            let open = move || {
                Video::open(&file, Some(range))
                    .map_err(|e| format!("opening the video {}: {}", file.display(), chain(&e)))
            };
            track_source(py, open, &s, &options, &out, progress)
        }
        _ => Err(PyValueError::new_err(
            "give exactly one of frames, folder and video",
        )),
    }
}

/// `track` on the source `open` makes, with the interpreter detached, telling `progress` each
/// frame; the track folder's path.
fn track_source<S: FrameSource + Send>(
    py: Python<'_>,
    open: impl FnOnce() -> Result<S, String> + Send,
    survey: &Survey,
    options: &TrackOptions,
    out: &Path,
    progress: Option<Py<PyAny>>,
) -> PyResult<PathBuf> {
    let mut p = Progress::new(progress, 0);
    let pr = &mut p;
    let dir = py
        .detach(move || {
            let src = open()?;
            pr.total = src.len_hint().unwrap_or(0);
            track(src, survey, options, out, |_, _| pr.tick())
                .map(|(d, _)| d)
                .map_err(|e| chain(&e))
        })
        .map_err(TrackError::new_err)?;
    p.finish()?;
    Ok(dir)
}

/// A frame source cut after `left` frames.
struct Limited<S> {
    inner: S,
    left: usize,
}

impl<S: FrameSource> FrameSource for Limited<S> {
    type Frame = S::Frame;
    fn size(&self) -> (usize, usize) {
        self.inner.size()
    }
    fn len_hint(&self) -> Option<usize> {
        self.inner.len_hint()
    }
    fn next_frame(&mut self) -> Result<Option<(usize, S::Frame)>, SourceError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        self.inner.next_frame()
    }
}

/// Scores the track folder `track` against the truth folder `truth` (a `truth/` folder or the
/// `simulate` output holding it), as `shaketrack validate`: returns `metrics.json` as a JSON
/// string and, with `out`, writes the validation folder there (series, figures, `report.html`,
/// `junit.xml`). `fail_above_mm` adds the CI gate's verdict (`gate` in the JSON).
#[pyfunction]
#[pyo3(signature = (track, truth, out=None, reference_frame=None, time_offset_s=0.0, allow_mismatch=false, fail_above_mm=None, force=false))]
#[allow(clippy::too_many_arguments)]
fn score(
    py: Python<'_>,
    track: PathBuf,
    truth: PathBuf,
    out: Option<PathBuf>,
    reference_frame: Option<usize>,
    time_offset_s: f64,
    allow_mismatch: bool,
    fail_above_mm: Option<f64>,
    force: bool,
) -> PyResult<String> {
    let gate = fail_above_mm
        .map(Gate::new)
        .transpose()
        .map_err(|e| PyValueError::new_err(chain(&e)))?;
    py.detach(move || -> Result<String, String> {
        if let Some(o) = &out {
            check_out(o, &[track.as_path(), truth.as_path()], force).map_err(|e| chain(&e))?;
        }
        let t = ScoredTrack::read(&track).map_err(|e| chain(&e))?;
        let g = TruthFolder::read(&truth).map_err(|e| chain(&e))?;
        let options = ValidateOptions {
            reference_frame,
            time_offset_s,
            allow_mismatch,
            ..ValidateOptions::default()
        };
        let (v, series) = validate::validate(&t, &g, &options, |_, _| {}).map_err(|e| chain(&e))?;
        let method = validated_method(&t);
        let report = match &gate {
            Some(g) => g.check(&method, &v),
            None => report_only(&method, &v),
        };
        if let Some(o) = &out {
            let staged = StagedDir::new_kind(o, "validate").map_err(|e| chain(&e))?;
            v.write(&series, staged.path()).map_err(|e| chain(&e))?;
            write_junit(
                &staged.path().join(JUNIT_FILE),
                std::slice::from_ref(&report),
            )
            .map_err(|e| chain(&e))?;
            drop(series);
            shaketrack::report::render_validation(staged.path()).map_err(|e| chain(&e))?;
            staged.commit().map_err(|e| chain(&e))?;
        }
        let mut json = serde_json::to_value(&v).map_err(|e| e.to_string())?;
        if let (true, Some(obj)) = (gate.is_some(), json.as_object_mut()) {
            let r = serde_json::to_value(&report).map_err(|e| e.to_string())?;
            obj.insert("gate".into(), r);
        }
        Ok(json.to_string())
    })
    .map_err(ScoreError::new_err)
}

/// The method a track folder's scores are gated as: `summary.json`'s `method`, else `track` (as
/// `validate` names it).
fn validated_method(t: &ScoredTrack) -> String {
    t.summary
        .get("method")
        .and_then(|m| m.as_str())
        .unwrap_or("track")
        .to_string()
}

/// Runs a study file's runs of shard `shard` (`I/N`, as `study --shard`) into `out`, then
/// aggregates the finished runs, as `shaketrack study`. Returns the summary as a JSON string and
/// the failed runs' messages.
#[pyfunction]
#[pyo3(signature = (file, out, shard="0/1", jobs=1, max_frames=None, rerun=false))]
fn run_study(
    py: Python<'_>,
    file: PathBuf,
    out: PathBuf,
    shard: &str,
    jobs: usize,
    max_frames: Option<usize>,
    rerun: bool,
) -> PyResult<(String, Vec<String>)> {
    use shaketrack::study::{Plan, RunStatus, Shard, StudyOptions, aggregate, prepare_root};
    let shard = Shard::parse(shard).map_err(|e| PyValueError::new_err(chain(&e)))?;
    py.detach(move || -> Result<(String, Vec<String>), String> {
        let mut plan = Plan::read(&file).map_err(|e| chain(&e))?;
        if max_frames.is_some() {
            plan.spec.max_frames = max_frames;
        }
        let scenes = plan.scene_files();
        let mut inputs: Vec<&Path> = vec![file.as_path()];
        inputs.extend(scenes.iter().map(PathBuf::as_path));
        prepare_root(&out, &["study"], &inputs).map_err(|e| chain(&e))?;
        let statuses = shaketrack::study::run_study(
            &plan,
            &StudyOptions {
                out: out.clone(),
                shard,
                jobs: jobs.max(1),
                max_frames,
                rerun,
            },
            &|_, _| {},
        )
        .map_err(|e| chain(&e))?;
        let failed = statuses
            .iter()
            .filter_map(|(_, s)| match s {
                RunStatus::Failed(e) => Some(chain(e)),
                _ => None,
            })
            .collect();
        let summary = aggregate(&plan, &out).map_err(|e| chain(&e))?;
        Ok((
            serde_json::to_string(&summary).map_err(|e| e.to_string())?,
            failed,
        ))
    })
    .map_err(ShaketrackError::new_err)
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", shaketrack::VERSION)?;
    m.add_class::<PyScene>()?;
    m.add_class::<Simulation>()?;
    m.add_function(wrap_pyfunction!(track_frames, m)?)?;
    m.add_function(wrap_pyfunction!(score, m)?)?;
    m.add_function(wrap_pyfunction!(run_study, m)?)?;
    m.add("ShaketrackError", py.get_type::<ShaketrackError>())?;
    m.add("SceneError", py.get_type::<SceneError>())?;
    m.add("SurveyError", py.get_type::<SurveyError>())?;
    m.add("TrackError", py.get_type::<TrackError>())?;
    m.add("ScoreError", py.get_type::<ScoreError>())?;
    Ok(())
}
