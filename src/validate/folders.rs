//! Reading the two folders the validator compares: a `track` output (`displacements.csv`,
//! `camera.csv`, `summary.json`) and a simulated truth folder (`targets.csv`, `camera.csv`,
//! `accelerometers.csv`, `truth.json`, as written by [`crate::motion::truth::write_truth`]).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::ValidateError;
use super::table::CsvReader;

/// One moving target's measured displacement, one sample per frame of [`TrackOutput::frames`].
#[derive(Debug, Clone)]
pub struct MeasuredTarget {
    /// Target id.
    pub id: String,
    /// World X displacement from the reference frame, m (`NaN`: not measured).
    pub x: Vec<f64>,
    /// World Y displacement, m.
    pub y: Vec<f64>,
    /// How each sample was recorded.
    pub status: Vec<SampleStatus>,
}

/// A measured sample's `status` in `displacements.csv` (every status `track` writes, see
/// [`crate::pipeline::track`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleStatus {
    /// `tracked`: a measurement.
    Tracked,
    /// `inferred`: a measurement of the rigid roof model (`--plane rigid`) at a target whose own
    /// track was lost or rejected as an outlier; scored like `tracked` (it is the displacement
    /// the analysis reports).
    Inferred,
    /// `nopose`: the frame had no camera pose.
    NoPose,
    /// `no_intersection`: the target's ray missed the roof plane.
    NoIntersection,
    /// `lost:<reason>`: the tracker lost the target.
    Lost,
    /// `missing`: the target was tracked but has no displacement in this frame.
    NotMeasured,
    /// The file has no row for this target and frame.
    Missing,
}

impl SampleStatus {
    fn parse(s: &str) -> Option<SampleStatus> {
        match s {
            "tracked" => Some(SampleStatus::Tracked),
            "inferred" => Some(SampleStatus::Inferred),
            "nopose" => Some(SampleStatus::NoPose),
            "no_intersection" => Some(SampleStatus::NoIntersection),
            "missing" => Some(SampleStatus::NotMeasured),
            _ if s.starts_with("lost") => Some(SampleStatus::Lost),
            _ => None,
        }
    }

    /// True for a sample that carries a measurement (`tracked`, `inferred`).
    pub fn is_measurement(self) -> bool {
        matches!(self, SampleStatus::Tracked | SampleStatus::Inferred)
    }
}

/// A camera pose per frame, as its centre in the world.
#[derive(Debug, Clone, Default)]
pub struct CameraTrack {
    /// Frame numbers.
    pub frame: Vec<usize>,
    /// Time, s.
    pub time_s: Vec<f64>,
    /// Camera centre in the world, m (`NaN` where no pose).
    pub centre: Vec<[f64; 3]>,
}

/// A `track` output folder.
#[derive(Debug, Clone)]
pub struct TrackOutput {
    /// The folder.
    pub dir: PathBuf,
    /// Consecutive frame numbers from the first to the last frame in `displacements.csv`.
    pub frames: Vec<usize>,
    /// Exposure start of each frame, s (from the file; filled in from the frame rate for a frame
    /// without rows).
    pub time_s: Vec<f64>,
    /// The moving targets, in order of first appearance.
    pub targets: Vec<MeasuredTarget>,
    /// Camera poses (`camera.csv`).
    pub camera: CameraTrack,
    /// `summary.json` as it is.
    pub summary: serde_json::Value,
    /// `provenance.json` (`None`: the folder has none).
    pub provenance: Option<super::Provenance>,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ValidateError + '_ {
    move |source| ValidateError::Io {
        path: path.display().to_string(),
        error: source,
    }
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, ValidateError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    serde_json::from_str(&text).map_err(|e| ValidateError::Json {
        path: path.display().to_string(),
        message: e.to_string(),
    })
}

/// Camera centre `C = −Rᵀ t` of a `camera_from_world` pose given as an axis-angle vector and a
/// translation.
pub fn camera_centre(r: [f64; 3], t: [f64; 3]) -> [f64; 3] {
    let rot = nalgebra::Rotation3::new(nalgebra::Vector3::new(r[0], r[1], r[2]));
    let c = -(rot.transpose() * nalgebra::Vector3::new(t[0], t[1], t[2]));
    [c.x, c.y, c.z]
}

fn read_camera(path: &Path, pose_columns: bool) -> Result<CameraTrack, ValidateError> {
    let mut t = CsvReader::open(path)?;
    let [cf, ct] = t.columns(["frame", "time_s"])?;
    let centre_cols = if !pose_columns && t.has("centre_x_m") {
        Some(t.columns(["centre_x_m", "centre_y_m", "centre_z_m"])?)
    } else {
        None
    };
    let pose_cols = t.columns(["rx", "ry", "rz", "tx_m", "ty_m", "tz_m"])?;
    let mut cam = CameraTrack::default();
    while let Some(row) = t.next_row()? {
        cam.frame.push(row.frame(cf)?);
        cam.time_s.push(row.number(ct)?);
        let c = match centre_cols {
            Some(cc) => [row.number(cc[0])?, row.number(cc[1])?, row.number(cc[2])?],
            None => {
                let mut v = [0.0; 6];
                for (k, c) in pose_cols.iter().enumerate() {
                    v[k] = row.number(*c)?;
                }
                camera_centre([v[0], v[1], v[2]], [v[3], v[4], v[5]])
            }
        };
        cam.centre.push(c);
    }
    Ok(cam)
}

impl TrackOutput {
    /// Reads a `track` output folder. Errors name the missing file, or the file and line of a
    /// malformed row: a field that does not parse, a `tracked` row whose displacement is not
    /// finite, a target and frame given twice (even with the same values: `track` writes one
    /// row for each, so a second one means the file was edited or concatenated).
    pub fn read(dir: &Path) -> Result<TrackOutput, ValidateError> {
        let summary: serde_json::Value = read_json(&dir.join("summary.json"))?;
        let path = dir.join("displacements.csv");
        let mut t = CsvReader::open(&path)?;
        let [cf, ct, cid, cx, cy, cs] =
            t.columns(["frame", "time_s", "target", "x_m", "y_m", "status"])?;
        // One compact sample per row, per target; spread over the frames below.
        struct Sample {
            frame: usize,
            x: f64,
            y: f64,
            status: SampleStatus,
            /// The row's line (for a duplicate's error; saturated, it stays in the padding).
            line: u32,
        }
        let mut first = usize::MAX;
        let mut last = 0;
        let mut order: Vec<String> = Vec::new();
        let mut slot: HashMap<String, usize> = HashMap::new();
        let mut samples: Vec<Vec<Sample>> = Vec::new();
        // Each frame's time (that of its last row).
        let mut times: BTreeMap<usize, f64> = BTreeMap::new();
        while let Some(row) = t.next_row()? {
            let frame = row.frame(cf)?;
            let time = row.number(ct)?;
            let status =
                SampleStatus::parse(row.text(cs)).ok_or_else(|| ValidateError::BadValue {
                    path: path.display().to_string(),
                    line: row.line(),
                    column: "status".into(),
                    value: row.text(cs).to_string(),
                })?;
            let (mut x, mut y) = (row.number(cx)?, row.number(cy)?);
            if status.is_measurement() && !(x.is_finite() && y.is_finite()) {
                let (name, col) = if x.is_finite() {
                    ("y_m", cy)
                } else {
                    ("x_m", cx)
                };
                return Err(ValidateError::Invalid {
                    path: format!("{}:{}", path.display(), row.line()),
                    message: format!(
                        "target {}, frame {frame}: a `{}` row with {} = {}: a measurement \
                         must be finite (a sample not measured has another status)",
                        row.text(cid),
                        row.text(cs),
                        name,
                        row.text(col)
                    ),
                });
            }
            if !status.is_measurement() {
                x = f64::NAN;
                y = f64::NAN;
            }
            first = first.min(frame);
            last = last.max(frame);
            times.insert(frame, time);
            let id = row.text(cid);
            let k = match slot.get(id) {
                Some(&k) => k,
                None => {
                    order.push(id.to_string());
                    slot.insert(id.to_string(), samples.len());
                    samples.push(Vec::new());
                    samples.len() - 1
                }
            };
            samples[k].push(Sample {
                frame,
                x,
                y,
                status,
                line: u32::try_from(row.line()).unwrap_or(u32::MAX),
            });
        }
        if order.is_empty() {
            return Err(ValidateError::Invalid {
                path: path.display().to_string(),
                message: "no rows".into(),
            });
        }
        let n = last - first + 1;
        let frames: Vec<usize> = (first..=last).collect();
        // Frame period from the first and last stamped frames; gaps are filled from it.
        let (&f0, &t0) = times.iter().next().expect("non-empty");
        let (&f1, &t1) = times.iter().next_back().expect("non-empty");
        let period = if f1 > f0 {
            (t1 - t0) / (f1 - f0) as f64
        } else {
            1.0 / 59.94
        };
        let time_s: Vec<f64> = frames
            .iter()
            .map(|k| {
                times
                    .get(k)
                    .copied()
                    .unwrap_or(t0 + (*k as f64 - f0 as f64) * period)
            })
            .collect();
        drop(times);
        let mut targets = Vec::with_capacity(order.len());
        for (id, rows) in order.into_iter().zip(samples) {
            let mut m = MeasuredTarget {
                id,
                x: vec![f64::NAN; n],
                y: vec![f64::NAN; n],
                status: vec![SampleStatus::Missing; n],
            };
            for r in &rows {
                let i = r.frame - first;
                if m.status[i] != SampleStatus::Missing {
                    let first_line = rows
                        .iter()
                        .find(|q| q.frame == r.frame)
                        .map_or(0, |q| q.line as usize);
                    return Err(ValidateError::DuplicateRow {
                        path: path.display().to_string(),
                        line: r.line as usize,
                        first_line,
                        target: m.id.clone(),
                        frame: r.frame,
                    });
                }
                m.x[i] = r.x;
                m.y[i] = r.y;
                m.status[i] = r.status;
            }
            targets.push(m);
        }
        let camera = read_camera(&dir.join("camera.csv"), true)?;
        Ok(TrackOutput {
            dir: dir.to_path_buf(),
            frames,
            time_s,
            targets,
            camera,
            summary,
            provenance: super::Provenance::read(dir)?,
        })
    }

    /// The reference frame of the displacements: `summary.json`'s `reference_frame`, else the
    /// first frame.
    pub fn reference_frame(&self) -> usize {
        self.summary
            .get("reference_frame")
            .and_then(|v| v.as_u64())
            .map(|v| v as usize)
            .unwrap_or(self.frames[0])
    }
}

/// An accelerometer channel listed in `truth.json`.
#[derive(Debug, Clone, Deserialize)]
pub struct ChannelInfo {
    /// Channel name (Table 5).
    pub channel: String,
    /// `x`, `y` or `z`.
    pub axis: String,
    /// Position, world m.
    pub position_m: [f64; 3],
    /// Roof region.
    pub region: u32,
}

/// A target listed in `truth.json`.
#[derive(Debug, Clone, Deserialize)]
pub struct TargetInfo {
    /// Identifier.
    pub id: String,
    /// Preset name (`1`, `3_R`, ...), `None` for an inline pattern.
    #[serde(rename = "type")]
    pub preset: Option<String>,
    /// Readable type label.
    pub label: String,
    /// `checkerboard` or `rings`.
    pub pattern: String,
    /// `ground`, `tower` or `roof`.
    pub mount: String,
    /// Roof region.
    pub region: Option<u32>,
    /// Tile side D of a checkerboard, m.
    pub tile_m: Option<f64>,
    /// A black-and-white checkerboard (Figure 16's population).
    #[serde(default)]
    pub black_and_white: bool,
    /// Outer ring diameter, m.
    pub ring_outer_diameter_m: Option<f64>,
    /// The pattern's feature size in pixels of the nominal camera (absent in older truth
    /// folders).
    #[serde(default)]
    pub feature_px: Option<f64>,
}

impl TargetInfo {
    /// The pattern group of Figures 13 and 15: `Type 1`, ..., or the label of an inline pattern.
    pub fn group(&self) -> String {
        match &self.preset {
            Some(p) => format!("Type {p}"),
            None => self.label.clone(),
        }
    }
}

/// Table 5 for one region.
#[derive(Debug, Clone, Deserialize)]
pub struct ComparisonInfo {
    /// Region number.
    pub region: u32,
    /// The X channel.
    pub x: String,
    /// The Y channel.
    pub y: String,
}

/// `truth.json`: what the validator reads of it.
#[derive(Debug, Clone, Deserialize)]
pub struct TruthInfo {
    /// Scene name.
    pub name: String,
    /// Scene file.
    #[serde(default)]
    pub scene: String,
    /// Ground-motion description (event, intensity).
    #[serde(default)]
    pub description: String,
    /// The scene seed.
    pub seed: u64,
    /// Tool version that wrote it.
    #[serde(default)]
    pub version: String,
    /// Frame rate, Hz.
    pub frame_rate_hz: f64,
    /// The frames simulated, `[first, end)` (a capacity hint when reading `targets.csv`).
    #[serde(default)]
    pub frames: Option<[usize; 2]>,
    /// Exposure time, s.
    #[serde(default)]
    pub exposure_s: f64,
    /// Rolling-shutter readout, s.
    #[serde(default)]
    pub rolling_shutter_readout_s: f64,
    /// Pre-event time, s.
    #[serde(default)]
    pub pre_event_s: f64,
    /// Accelerometer rate, Hz.
    pub accelerometer_rate_hz: f64,
    /// Achieved peak input accelerations X, Y, Z, g.
    pub peak_input_acceleration_g: [f64; 3],
    /// Peak roof displacement X, Y at the plan centre, m.
    #[serde(default)]
    pub peak_roof_displacement_m: [f64; 2],
    /// The accelerometer channels.
    pub channels: Vec<ChannelInfo>,
    /// The targets (absent in truth folders written before this field existed).
    #[serde(default)]
    pub targets: Vec<TargetInfo>,
    /// Table 5 for this test (empty: each region's own X and Y channels).
    #[serde(default)]
    pub comparison: Vec<ComparisonInfo>,
}

/// One target's exact truth per frame, over consecutive frames from `first_frame`.
#[derive(Debug, Clone, Default)]
pub struct TruthTarget {
    /// The frame of the first sample.
    pub first_frame: usize,
    /// The instant its centre was exposed, s.
    pub time_s: Vec<f64>,
    /// Displacement from rest, world X, Y, Z, m.
    pub displacement: Vec<[f64; 3]>,
}

impl TruthTarget {
    /// The sample index of `frame`, if the truth has it.
    pub fn sample(&self, frame: usize) -> Option<usize> {
        let i = frame.checked_sub(self.first_frame)?;
        (i < self.time_s.len()).then_some(i)
    }
}

/// A simulated truth folder.
#[derive(Debug, Clone)]
pub struct TruthFolder {
    /// The folder (the one holding `truth.json`).
    pub dir: PathBuf,
    /// `truth.json`.
    pub info: TruthInfo,
    /// Exact truth per moving (roof) target id: the validator scores only those, and the
    /// stationary targets do not move.
    pub targets: HashMap<String, TruthTarget>,
    /// All target ids in file order.
    pub target_order: Vec<String>,
    /// The true camera centre per frame.
    pub camera: CameraTrack,
    /// Accelerometer sample times' origin, s.
    pub acc_start_s: f64,
    /// Accelerometer sampling interval, s.
    pub acc_dt_s: f64,
    /// Accelerometer channels by name, m/s².
    pub acc: HashMap<String, Vec<f64>>,
    /// `provenance.json` (`None`: the folder has none).
    pub provenance: Option<super::Provenance>,
}

impl TruthFolder {
    /// Reads a truth folder: `dir` itself or `dir/truth`.
    pub fn read(dir: &Path) -> Result<TruthFolder, ValidateError> {
        let dir = if !dir.join("truth.json").exists() && dir.join("truth").is_dir() {
            dir.join("truth")
        } else {
            dir.to_path_buf()
        };
        let info: TruthInfo = read_json(&dir.join("truth.json"))?;
        let path = dir.join("targets.csv");
        let mut t = CsvReader::open(&path)?;
        let [cf, ct, cid, cx, cy, cz] =
            t.columns(["frame", "time_s", "target", "dx_m", "dy_m", "dz_m"])?;
        let moving = |id: &str| {
            info.targets
                .iter()
                .find(|t| t.id == id)
                .is_none_or(|t| t.mount == "roof")
        };
        // Rows per target: one per frame (but never more than the file could hold).
        let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0) as usize;
        let rows = info
            .frames
            .map_or(0, |[a, b]| b.saturating_sub(a))
            .min(bytes / 40);
        let mut targets: HashMap<String, TruthTarget> = HashMap::new();
        let mut target_order = Vec::new();
        // Per id: whether it is kept (moving).
        let mut seen: HashMap<String, bool> = HashMap::new();
        while let Some(row) = t.next_row()? {
            let id = row.text(cid);
            let keep = match seen.get(id) {
                Some(&k) => k,
                None => {
                    target_order.push(id.to_string());
                    let k = moving(id);
                    seen.insert(id.to_string(), k);
                    k
                }
            };
            if !keep {
                continue;
            }
            let frame = row.frame(cf)?;
            let e = match targets.get_mut(id) {
                Some(e) => e,
                None => targets.entry(id.to_string()).or_insert(TruthTarget {
                    first_frame: frame,
                    time_s: Vec::with_capacity(rows),
                    displacement: Vec::with_capacity(rows),
                }),
            };
            let expected = e.first_frame + e.time_s.len();
            if frame != expected {
                return Err(ValidateError::Invalid {
                    path: format!("{}:{}", path.display(), row.line()),
                    message: format!(
                        "target {id}: frame {frame} where frame {expected} was expected (the \
                         truth has one row per target and frame, frame after frame)"
                    ),
                });
            }
            e.time_s.push(row.number(ct)?);
            e.displacement
                .push([row.number(cx)?, row.number(cy)?, row.number(cz)?]);
        }
        let camera = read_camera(&dir.join("camera.csv"), false)?;
        let path = dir.join("accelerometers.csv");
        let mut a = CsvReader::open(&path)?;
        let ctime = a.column("time_s")?;
        let channels: Vec<(usize, String)> = a
            .header
            .iter()
            .enumerate()
            .filter_map(|(c, name)| Some((c, name.strip_suffix("_m_s2")?.to_string())))
            .collect();
        let mut times = Vec::new();
        let mut columns: Vec<Vec<f64>> = vec![Vec::new(); channels.len()];
        while let Some(row) = a.next_row()? {
            times.push(row.number(ctime)?);
            for ((c, _), v) in channels.iter().zip(&mut columns) {
                v.push(row.number(*c)?);
            }
        }
        if times.len() < 2 {
            return Err(ValidateError::Invalid {
                path: path.display().to_string(),
                message: "fewer than two samples".into(),
            });
        }
        let acc: HashMap<String, Vec<f64>> = channels
            .into_iter()
            .map(|(_, name)| name)
            .zip(columns)
            .collect();
        if !(info.accelerometer_rate_hz > 0.0 && info.accelerometer_rate_hz <= 1.0e5) {
            return Err(ValidateError::Invalid {
                path: dir.join("truth.json").display().to_string(),
                message: format!(
                    "accelerometer_rate_hz {} is not a finite number in (0, 100000] Hz",
                    info.accelerometer_rate_hz
                ),
            });
        }
        let acc_dt_s = 1.0 / info.accelerometer_rate_hz;
        let provenance = super::Provenance::read(&dir)?;
        Ok(TruthFolder {
            dir,
            info,
            targets,
            target_order,
            camera,
            acc_start_s: times[0],
            acc_dt_s,
            acc,
            provenance,
        })
    }

    /// The target's entry in `truth.json`, if listed.
    pub fn target_info(&self, id: &str) -> Option<&TargetInfo> {
        self.info.targets.iter().find(|t| t.id == id)
    }

    /// The X and Y channels taken as the truth for `region`: Table 5 from `truth.json`, else
    /// the region's first X and first Y channel.
    pub fn comparison_channels(&self, region: u32) -> Option<(String, String)> {
        if let Some(c) = self.info.comparison.iter().find(|c| c.region == region) {
            return Some((c.x.clone(), c.y.clone()));
        }
        let pick = |axis: &str| {
            self.info
                .channels
                .iter()
                .find(|c| c.region == region && c.axis == axis)
                .map(|c| c.channel.clone())
        };
        Some((pick("x")?, pick("y")?))
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    /// A track folder with one row per status `track` writes (`pipeline::track`'s table).
    fn folder(rows: &[&str]) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let mut text = String::from("frame,time_s,target,x_m,y_m,status\n");
        for r in rows {
            text.push_str(r);
            text.push('\n');
        }
        std::fs::write(dir.path().join("displacements.csv"), text).unwrap();
        std::fs::write(
            dir.path().join("camera.csv"),
            "frame,time_s,rx,ry,rz,tx_m,ty_m,tz_m\n0,0.0,0,0,0,0,0,1\n",
        )
        .unwrap();
        std::fs::write(dir.path().join("summary.json"), r#"{"reference_frame":0}"#).unwrap();
        dir
    }

    #[test]
    fn every_status_track_writes_is_read() {
        let d = folder(&[
            "0,0.0,r1,0.0,0.0,tracked",
            "1,0.1,r1,0.001,0.002,inferred",
            "2,0.2,r1,NaN,NaN,no_intersection",
            "3,0.3,r1,NaN,NaN,nopose",
            "4,0.4,r1,NaN,NaN,lost:occluded",
            "5,0.5,r1,NaN,NaN,missing",
        ]);
        let t = TrackOutput::read(d.path()).unwrap();
        let m = &t.targets[0];
        use SampleStatus::*;
        assert_eq!(
            m.status,
            [Tracked, Inferred, NoIntersection, NoPose, Lost, NotMeasured]
        );
        // An inferred sample is a measurement; the others are not.
        assert_eq!((m.x[1], m.y[1]), (0.001, 0.002));
        assert!(m.x[2..].iter().all(|v| v.is_nan()));
    }

    #[test]
    fn an_inferred_row_must_be_finite() {
        let d = folder(&["0,0.0,r1,0.0,0.0,tracked", "1,0.1,r1,NaN,0.0,inferred"]);
        let e = TrackOutput::read(d.path()).unwrap_err().to_string();
        assert!(
            e.contains("displacements.csv:3") && e.contains("`inferred` row"),
            "{e}"
        );
    }

    #[test]
    fn an_unknown_status_names_file_line_and_value() {
        let d = folder(&["0,0.0,r1,0.0,0.0,tracked", "1,0.1,r1,0.0,0.0,guessed"]);
        let e = TrackOutput::read(d.path()).unwrap_err().to_string();
        assert!(
            e.contains("displacements.csv:3") && e.contains("guessed"),
            "{e}"
        );
    }
}
