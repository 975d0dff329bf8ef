//! The survey file: the documented TOML a real user writes (and the simulator writes for its own
//! frames).
//!
//! ```toml
//! format = "shaketrack-survey-1"
//!
//! [camera]                       # OpenCV intrinsics of the recorded frames …
//! fx = 3743.7
//! fy = 3743.7
//! cx = 1919.5
//! cy = 1079.5
//! width = 3840
//! height = 2160
//! distortion = { k1 = -0.02, k2 = 0.05, p1 = 0.0, p2 = 0.0, k3 = 0.0 }
//! # … or an Agisoft Metashape calibration export instead of the keys above:
//! # metashape_xml = "p1-calibration.xml"
//!
//! [video]
//! frame_rate_hz = 59.94          # frames per second
//! start_time_s = 0.0             # time of frame 0's exposure start
//! reference_frame = 0            # the frame the ROIs are given in (displacements are relative to it)
//!
//! [[stationary]]                 # targets with surveyed world coordinates (ground, towers)
//! id = "G1"
//! type = "A"                     # a preset of Table 4 …
//! world_m = [-15.2, 8.1, 0.0]    # target centre, world X Y Z
//! roi_px = [812.0, 402.0]        # initial ROI centre in the reference frame (OpenCV pixels)
//!
//! [[moving]]                     # targets on the roof
//! id = "R07"
//! pattern = { checkerboard = { rows = 3, cols = 3, tile_m = 0.0667, first_tile_dark = true } }
//! z0_m = 20.73                   # the plane Z = Z0 the target moves in
//! roi_px = [1903.0, 1088.0]
//! region = 1                     # optional: roof region, for the comparison plan
//! # corners = 6                  # optional: corners the article's detector keeps (default: the
//! #                              # preset's rule, else the interior corners, else the whole lattice)
//! ```
//!
//! A pattern is either `type` (a preset name) or `pattern` (any checkerboard or ring target, the
//! catalogue's parametric description). Unknown keys are errors; every error names the file and
//! line. Target ids are 1 to 64 characters from `A-Z a-z 0-9 _ . -` ([`crate::scene::check_id`]).
//!
//! A survey written by the simulator also has a `[simulation]` table (`scene_digest`, `seed`):
//! the test it was drawn from, which `track` records as provenance ([`Simulation`]).

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use toml::Spanned;

use crate::geometry::{Camera, Distortion, Point2, Point3};
use crate::limits::{
    DISTORTION, FOCAL_PX, FRAME_RATE_HZ, Interval, MAX_FRAMES, MAX_IMAGE_SIDE, PIXEL_PX, WORLD_M,
    check_count,
};
use crate::scene::{Pattern, Preset};
use crate::track::Method;

use super::metashape::{MetashapeError, read_metashape_calibration};

/// The format tag written in every survey file.
pub const FORMAT: &str = "shaketrack-survey-1";

/// Why a survey file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum SurveyError {
    /// The file could not be read or written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The cause (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// TOML syntax or schema error.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A semantic error at a place in the file.
    #[error("{path}:{line}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The Metashape calibration it names could not be imported.
    #[error(transparent)]
    Metashape(#[from] MetashapeError),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraSpec {
    fx: Option<f64>,
    fy: Option<f64>,
    cx: Option<f64>,
    cy: Option<f64>,
    #[serde(default)]
    skew: f64,
    width: Option<u32>,
    height: Option<u32>,
    #[serde(default)]
    distortion: Distortion,
    metashape_xml: Option<Spanned<PathBuf>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VideoSpec {
    frame_rate_hz: f64,
    #[serde(default)]
    start_time_s: f64,
    #[serde(default)]
    reference_frame: usize,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetSpec {
    id: Spanned<String>,
    #[serde(rename = "type")]
    kind: Option<Spanned<String>>,
    pattern: Option<Spanned<Pattern>>,
    world_m: Option<[f64; 3]>,
    z0_m: Option<f64>,
    roi_px: [f64; 2],
    region: Option<u32>,
    corners: Option<usize>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SurveySpec {
    format: Spanned<String>,
    camera: Spanned<CameraSpec>,
    video: Spanned<VideoSpec>,
    #[serde(default)]
    simulation: Option<Simulation>,
    #[serde(default)]
    stationary: Vec<TargetSpec>,
    #[serde(default)]
    moving: Vec<TargetSpec>,
}

/// `[video] start_time_s`: within about 30 years of zero (a time of day or an epoch offset, in
/// seconds).
pub const START_TIME_S: Interval = Interval::closed(-1.0e9, 1.0e9, "s");

/// The fewest corners the article's detector may keep (a homography needs four).
pub const MIN_CORNERS: usize = 4;

/// One surveyed target.
#[derive(Debug, Clone, PartialEq)]
pub struct SurveyTarget {
    /// Identifier (unique in the file).
    pub id: String,
    /// The preset it was given as, if any.
    pub preset: Option<Preset>,
    /// Its exact geometry.
    pub pattern: Pattern,
    /// Stationary targets: the surveyed world coordinates of the centre.
    pub world_m: Option<Point3>,
    /// Moving targets: the height Z0 of the plane they move in.
    pub z0_m: Option<f64>,
    /// Initial ROI centre in the reference frame, OpenCV pixels.
    pub roi_px: Point2,
    /// Roof region (moving targets), for the comparison plan.
    pub region: Option<u32>,
    /// Checkerboards: the number of corners the detector keeps, when the file sets it.
    pub corners: Option<usize>,
}

impl SurveyTarget {
    /// The number of corners the checkerboard detector of `method` keeps for this target;
    /// `None` for rings. The refined detector works on the board's interior X-junctions
    /// (`(rows - 1)(cols - 1)`). The article's keeps the file's `corners`, else the preset's rule
    /// (16, 9 or 7), else the interior corners when there are at least four, else the whole
    /// lattice (outline corners included, as the article does for its 2 x 2 boards).
    pub fn corners_to_keep(&self, method: Method) -> Option<usize> {
        let Pattern::Checkerboard(b) = &self.pattern else {
            return None;
        };
        let interior = (b.rows as usize).saturating_sub(1) * (b.cols as usize).saturating_sub(1);
        if method == Method::Refined {
            return Some(interior);
        }
        if let Some(n) = self.corners {
            return Some(n);
        }
        if let Some(p) = self.preset {
            return p.corners_to_keep();
        }
        Some(if interior >= 4 {
            interior
        } else {
            (b.rows as usize + 1) * (b.cols as usize + 1)
        })
    }
}

/// The optional `[simulation]` table of a survey written by the simulator (`simulate`, `run`):
/// the test it was drawn from. Provenance only: the analysis never reads it; `track` copies it
/// into its `provenance.json` so that `validate` can tell whether a truth belongs to the track.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
    /// Digest of the resolved scene ([`crate::scene::Scene::digest`]).
    pub scene_digest: String,
    /// The scene's seed.
    pub seed: u64,
}

/// Everything a user knows besides the frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Survey {
    /// The calibrated camera of the recorded frames.
    pub camera: Camera,
    /// Frame rate, frames per second.
    pub frame_rate_hz: f64,
    /// Exposure start of frame 0, seconds.
    pub start_time_s: f64,
    /// The reference frame (ROIs are given in it; displacements are relative to it).
    pub reference_frame: usize,
    /// Targets with surveyed world coordinates.
    pub stationary: Vec<SurveyTarget>,
    /// Targets on the moving structure.
    pub moving: Vec<SurveyTarget>,
    /// What a simulated survey was drawn from (`None` in a user's survey).
    pub simulation: Option<Simulation>,
}

fn line_of(text: &str, span: &Range<usize>) -> usize {
    text[..span.start.min(text.len())].matches('\n').count() + 1
}

impl Survey {
    /// Reads a survey file.
    pub fn read(path: &Path) -> Result<Survey, SurveyError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SurveyError::Io {
            path: name.clone(),
            error: source,
        })?;
        Survey::parse(&text, path)
    }

    /// Parses survey text; `path` names it in errors and anchors relative paths.
    pub fn parse(text: &str, path: &Path) -> Result<Survey, SurveyError> {
        let name = path.display().to_string();
        let spec: SurveySpec = toml::from_str(text).map_err(|e| SurveyError::Parse {
            path: name.clone(),
            line: e.span().map(|s| line_of(text, &s)).unwrap_or(1),
            message: e.message().trim().to_string(),
        })?;
        let invalid = |span: &Range<usize>, message: String| SurveyError::Invalid {
            path: name.clone(),
            line: line_of(text, span),
            message,
        };
        if spec.format.get_ref() != FORMAT {
            return Err(invalid(
                &spec.format.span(),
                format!("format {:?} is not {FORMAT:?}", spec.format.get_ref()),
            ));
        }
        let cam_span = spec.camera.span();
        let c = spec.camera.into_inner();
        let camera = match (&c.metashape_xml, c.fx, c.fy, c.cx, c.cy, c.width, c.height) {
            (Some(xml), None, None, None, None, None, None) => {
                let p = path.parent().unwrap_or(Path::new(".")).join(xml.get_ref());
                read_metashape_calibration(&p)?
            }
            (None, Some(fx), Some(fy), Some(cx), Some(cy), Some(width), Some(height)) => Camera {
                fx,
                fy,
                cx,
                cy,
                skew: c.skew,
                width,
                height,
                distortion: c.distortion,
            },
            _ => {
                return Err(invalid(
                    &cam_span,
                    "[camera] needs either fx, fy, cx, cy, width, height (OpenCV form) or metashape_xml alone".into(),
                ));
            }
        };
        let d = camera.distortion;
        for (key, v, range) in [
            ("fx", camera.fx, FOCAL_PX),
            ("fy", camera.fy, FOCAL_PX),
            ("cx", camera.cx, PIXEL_PX),
            ("cy", camera.cy, PIXEL_PX),
            ("skew", camera.skew, PIXEL_PX),
            ("distortion.k1", d.k1, DISTORTION),
            ("distortion.k2", d.k2, DISTORTION),
            ("distortion.p1", d.p1, DISTORTION),
            ("distortion.p2", d.p2, DISTORTION),
            ("distortion.k3", d.k3, DISTORTION),
            ("distortion.k4", d.k4, DISTORTION),
            ("distortion.k5", d.k5, DISTORTION),
            ("distortion.k6", d.k6, DISTORTION),
        ] {
            range
                .check(v)
                .map_err(|e| invalid(&cam_span, format!("[camera] {key}: {e}")))?;
        }
        for (key, v) in [("width", camera.width), ("height", camera.height)] {
            check_count(v.into(), 1, MAX_IMAGE_SIDE.into())
                .map_err(|e| invalid(&cam_span, format!("[camera] {key}: {e}")))?;
        }
        let video_span = spec.video.span();
        let video = spec.video.into_inner();
        FRAME_RATE_HZ
            .check(video.frame_rate_hz)
            .map_err(|e| invalid(&video_span, format!("[video] frame_rate_hz: {e}")))?;
        START_TIME_S
            .check(video.start_time_s)
            .map_err(|e| invalid(&video_span, format!("[video] start_time_s: {e}")))?;
        check_count(video.reference_frame as u64, 0, MAX_FRAMES as u64 - 1)
            .map_err(|e| invalid(&video_span, format!("[video] reference_frame: {e}")))?;
        let mut ids = std::collections::BTreeSet::new();
        let mut convert = |t: TargetSpec, stationary: bool| -> Result<SurveyTarget, SurveyError> {
            let id_span = t.id.span();
            let id = t.id.into_inner();
            crate::scene::check_id(&id).map_err(|m| {
                let table = if stationary { "stationary" } else { "moving" };
                invalid(&id_span, format!("[[{table}]] `id`: {m}"))
            })?;
            if !ids.insert(id.clone()) {
                return Err(invalid(&id_span, format!("target {id:?} appears twice")));
            }
            let (preset, pattern) = match (t.kind, t.pattern) {
                (Some(k), None) => {
                    let p = Preset::from_name(k.get_ref()).ok_or_else(|| {
                        invalid(
                            &k.span(),
                            format!("target {id:?}: unknown type {:?} (presets: A, B, C, 1, 2, 3, 3_R, 3_M, 3_S, 4)", k.get_ref()),
                        )
                    })?;
                    (Some(p), p.pattern())
                }
                (None, Some(p)) => {
                    let span = p.span();
                    let p = p.into_inner();
                    p.validate()
                        .map_err(|e| invalid(&span, format!("target {id:?}: {e}")))?;
                    (None, p)
                }
                _ => {
                    return Err(invalid(
                        &id_span,
                        format!("target {id:?}: give exactly one of `type` and `pattern`"),
                    ));
                }
            };
            let kind = if stationary { "stationary" } else { "moving" };
            let range = |key: &str, v: f64, range: Interval| {
                range
                    .check(v)
                    .map(|_| ())
                    .map_err(|e| invalid(&id_span, format!("{kind} target {id:?}: {key}: {e}")))
            };
            for v in t.roi_px {
                range("roi_px", v, PIXEL_PX)?;
            }
            for v in t.world_m.iter().flatten() {
                range("world_m", *v, WORLD_M)?;
            }
            if let Some(z) = t.z0_m {
                range("z0_m", z, WORLD_M)?;
            }
            if let Some(n) = t.corners {
                let Pattern::Checkerboard(b) = &pattern else {
                    return Err(invalid(
                        &id_span,
                        format!("{kind} target {id:?}: corners is for checkerboards only"),
                    ));
                };
                let lattice = (b.rows as u64 + 1) * (b.cols as u64 + 1);
                check_count(n as u64, MIN_CORNERS as u64, lattice).map_err(|e| {
                    invalid(
                        &id_span,
                        format!(
                            "{kind} target {id:?}: corners {e} (the {lattice} corners of its \
                             {} x {} tile lattice; a homography needs {MIN_CORNERS})",
                            b.rows, b.cols
                        ),
                    )
                })?;
            }
            let roi = Point2::new(t.roi_px[0], t.roi_px[1]);
            if !camera.contains(roi) {
                return Err(invalid(
                    &id_span,
                    format!(
                        "target {id:?}: roi_px [{}, {}] is outside the {}x{} frame",
                        t.roi_px[0], t.roi_px[1], camera.width, camera.height
                    ),
                ));
            }
            if stationary {
                let w = t.world_m.ok_or_else(|| {
                    invalid(&id_span, format!("stationary target {id:?} needs world_m"))
                })?;
                if t.z0_m.is_some() {
                    return Err(invalid(
                        &id_span,
                        format!("stationary target {id:?}: z0_m is for moving targets"),
                    ));
                }
                Ok(SurveyTarget {
                    id,
                    preset,
                    pattern,
                    world_m: Some(Point3::new(w[0], w[1], w[2])),
                    z0_m: None,
                    roi_px: roi,
                    region: t.region,
                    corners: t.corners,
                })
            } else {
                let z0 = t
                    .z0_m
                    .ok_or_else(|| invalid(&id_span, format!("moving target {id:?} needs z0_m")))?;
                if t.world_m.is_some() {
                    return Err(invalid(
                        &id_span,
                        format!("moving target {id:?}: world_m is for stationary targets"),
                    ));
                }
                Ok(SurveyTarget {
                    id,
                    preset,
                    pattern,
                    world_m: None,
                    z0_m: Some(z0),
                    roi_px: roi,
                    region: t.region,
                    corners: t.corners,
                })
            }
        };
        let stationary = spec
            .stationary
            .into_iter()
            .map(|t| convert(t, true))
            .collect::<Result<Vec<_>, _>>()?;
        let moving = spec
            .moving
            .into_iter()
            .map(|t| convert(t, false))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Survey {
            camera,
            frame_rate_hz: video.frame_rate_hz,
            start_time_s: video.start_time_s,
            reference_frame: video.reference_frame,
            stationary,
            moving,
            simulation: spec.simulation,
        })
    }

    /// The survey as TOML text in the documented format (inverse of [`Survey::parse`]).
    pub fn to_toml(&self) -> String {
        #[derive(Serialize)]
        struct OutTarget<'a> {
            id: &'a str,
            #[serde(rename = "type", skip_serializing_if = "Option::is_none")]
            kind: Option<&'a str>,
            #[serde(skip_serializing_if = "Option::is_none")]
            pattern: Option<&'a Pattern>,
            #[serde(skip_serializing_if = "Option::is_none")]
            world_m: Option<[f64; 3]>,
            #[serde(skip_serializing_if = "Option::is_none")]
            z0_m: Option<f64>,
            roi_px: [f64; 2],
            #[serde(skip_serializing_if = "Option::is_none")]
            region: Option<u32>,
            #[serde(skip_serializing_if = "Option::is_none")]
            corners: Option<usize>,
        }
        #[derive(Serialize)]
        struct OutVideo {
            frame_rate_hz: f64,
            start_time_s: f64,
            reference_frame: usize,
        }
        #[derive(Serialize)]
        struct Out<'a> {
            format: &'a str,
            camera: &'a Camera,
            video: OutVideo,
            #[serde(skip_serializing_if = "Option::is_none")]
            simulation: Option<&'a Simulation>,
            stationary: Vec<OutTarget<'a>>,
            moving: Vec<OutTarget<'a>>,
        }
        fn target(t: &SurveyTarget) -> OutTarget<'_> {
            OutTarget {
                id: &t.id,
                kind: t.preset.map(|p| p.name()),
                pattern: if t.preset.is_some() {
                    None
                } else {
                    Some(&t.pattern)
                },
                world_m: t.world_m.map(|p| [p.x, p.y, p.z]),
                z0_m: t.z0_m,
                roi_px: [t.roi_px.x, t.roi_px.y],
                region: t.region,
                corners: t.corners,
            }
        }
        let out = Out {
            format: FORMAT,
            camera: &self.camera,
            video: OutVideo {
                frame_rate_hz: self.frame_rate_hz,
                start_time_s: self.start_time_s,
                reference_frame: self.reference_frame,
            },
            simulation: self.simulation.as_ref(),
            stationary: self.stationary.iter().map(target).collect(),
            moving: self.moving.iter().map(target).collect(),
        };
        toml::to_string(&out).expect("a survey always serialises")
    }

    /// Writes the survey file.
    pub fn write(&self, path: &Path) -> Result<(), SurveyError> {
        std::fs::write(path, self.to_toml()).map_err(|source| SurveyError::Io {
            path: path.display().to_string(),
            error: source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"format = "shaketrack-survey-1"

[camera]
fx = 3743.7
fy = 3743.9
cx = 1919.5
cy = 1079.5
width = 3840
height = 2160
distortion = { k1 = -0.02, k2 = 0.05, p1 = 1e-4, p2 = 0.0, k3 = 0.0 }

[video]
frame_rate_hz = 59.94
start_time_s = 0.5
reference_frame = 3

[[stationary]]
id = "G1"
type = "A"
world_m = [-15.2, 8.1, 0.0]
roi_px = [812.0, 402.0]

[[moving]]
id = "R07"
pattern = { checkerboard = { rows = 3, cols = 4, tile_m = 0.0667, dark = "black", light = "white", first_tile_dark = true } }
z0_m = 20.73
roi_px = [1903.0, 1088.0]
region = 1
"#;

    fn parse(text: &str) -> Result<Survey, SurveyError> {
        Survey::parse(text, Path::new("site/survey.toml"))
    }

    /// `GOOD` with `from` replaced by `to` (which must occur).
    fn edited(from: &str, to: &str) -> String {
        assert!(GOOD.contains(from), "{from}");
        GOOD.replacen(from, to, 1)
    }

    /// The 1-based line of `text` that contains `needle`.
    fn line_with(text: &str, needle: &str) -> usize {
        1 + text.lines().position(|l| l.contains(needle)).expect(needle)
    }

    fn error_line(text: &str) -> (usize, String) {
        match parse(text).unwrap_err() {
            SurveyError::Parse {
                path,
                line,
                message,
            }
            | SurveyError::Invalid {
                path,
                line,
                message,
            } => {
                assert_eq!(path, "site/survey.toml");
                (line, message)
            }
            e => panic!("{e}"),
        }
    }

    #[test]
    fn documented_example_reads_and_round_trips() {
        let s = parse(GOOD).unwrap();
        assert_eq!(s.camera.fy, 3743.9);
        assert_eq!(s.camera.distortion.p1, 1e-4);
        assert_eq!(
            (s.frame_rate_hz, s.start_time_s, s.reference_frame),
            (59.94, 0.5, 3)
        );
        assert_eq!(s.stationary[0].preset, Some(Preset::A));
        assert_eq!(s.stationary[0].world_m, Some(Point3::new(-15.2, 8.1, 0.0)));
        let m = &s.moving[0];
        assert_eq!((m.preset, m.z0_m, m.region), (None, Some(20.73), Some(1)));
        // A 3 x 4 tile board has 2 x 3 interior corners; a preset keeps its own count.
        assert_eq!(m.corners_to_keep(Method::Article), Some(6));
        assert_eq!(m.corners_to_keep(Method::Refined), Some(6));
        assert_eq!(s.stationary[0].corners_to_keep(Method::Article), Some(16));
        assert_eq!(s.stationary[0].corners_to_keep(Method::Refined), Some(4));
        let again = parse(&s.to_toml()).unwrap();
        assert_eq!(again, s);
    }

    #[test]
    fn the_module_example_is_a_valid_file() {
        let doc: String = include_str!("file.rs")
            .lines()
            .skip_while(|l| !l.starts_with("//! ```toml"))
            .skip(1)
            .take_while(|l| !l.starts_with("//! ```"))
            .map(|l| {
                l.strip_prefix("//! ")
                    .or(l.strip_prefix("//!"))
                    .unwrap_or(l)
            })
            .collect::<Vec<_>>()
            .join("\n");
        let s = parse(&doc).unwrap();
        assert_eq!((s.stationary.len(), s.moving.len()), (1, 1));
    }

    #[test]
    fn errors_name_the_line() {
        let (line, msg) = error_line(&edited("start_time_s = 0.5", "start_time = 0.5"));
        assert_eq!(line, line_with(GOOD, "start_time_s"), "{msg}");
        assert!(msg.contains("start_time"), "{msg}");

        let (line, msg) = error_line(&edited("type = \"A\"", "type = \"Z\""));
        assert_eq!(line, line_with(GOOD, "type = \"A\""));
        assert!(msg.contains("unknown type \"Z\""), "{msg}");

        let (line, msg) = error_line(&edited("id = \"R07\"", "id = \"G1\""));
        assert_eq!(line, line_with(GOOD, "id = \"R07\""));
        assert!(msg.contains("appears twice"), "{msg}");

        let (line, msg) = error_line(&edited("world_m = [-15.2, 8.1, 0.0]\n", ""));
        assert_eq!(line, line_with(GOOD, "id = \"G1\""));
        assert!(msg.contains("needs world_m"), "{msg}");

        let (line, msg) = error_line(&edited(
            "roi_px = [1903.0, 1088.0]",
            "roi_px = [3903.0, 1088.0]",
        ));
        assert_eq!(line, line_with(GOOD, "id = \"R07\""));
        assert!(msg.contains("outside the 3840x2160 frame"), "{msg}");

        let (line, msg) = error_line(&edited("tile_m = 0.0667", "tile_m = -0.0667"));
        assert_eq!(line, line_with(GOOD, "rows = 3"));
        assert!(msg.contains("R07"), "{msg}");

        let (_, msg) = error_line(&edited("fx = 3743.7\n", ""));
        assert!(msg.contains("OpenCV form"), "{msg}");

        let (line, msg) = error_line(&edited("shaketrack-survey-1", "survey-0"));
        assert_eq!(line, 1);
        assert!(msg.contains("survey-0"), "{msg}");
    }

    #[test]
    fn metashape_calibration_is_read_beside_the_survey() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("cal.xml"),
            r#"<?xml version="1.0" encoding="UTF-8"?>
<calibration>
  <projection>frame</projection>
  <width>3840</width>
  <height>2160</height>
  <resolution width="3840" height="2160"/>
  <f>3740.5</f>
  <cx>4.5</cx>
  <cy>-2.0</cy>
  <k1>-0.01</k1>
</calibration>
"#,
        )
        .unwrap();
        let text = GOOD
            .lines()
            .filter(|l| {
                !l.starts_with("fx")
                    && !l.starts_with("fy")
                    && !l.starts_with("cx")
                    && !l.starts_with("cy")
                    && !l.starts_with("width")
                    && !l.starts_with("height")
                    && !l.starts_with("distortion")
            })
            .map(|l| {
                if l == "[camera]" {
                    "[camera]\nmetashape_xml = \"cal.xml\""
                } else {
                    l
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let path = dir.path().join("survey.toml");
        std::fs::write(&path, text).unwrap();
        let s = Survey::read(&path).unwrap();
        assert_eq!(s.camera.fx, 3740.5);
        assert_eq!(s.camera.distortion.k1, -0.01);
        std::fs::remove_file(dir.path().join("cal.xml")).unwrap();
        let e = Survey::read(&path).unwrap_err().to_string();
        assert!(e.contains("cal.xml"), "{e}");
    }
}
