//! The checkerboard and ring trackers on our own renderer's frames (`src/render/`, public API
//! only), against the exact projection of the targets' centres: the CD Phase II setting
//! (`RenderScene::cd_phase2_empty`: P1 camera, timber roof at 20.73 m) with one target of each
//! pattern type on the roof, the camera 55 m above the platen tilted by 3°, the roof moved
//! rigidly between frames (a step per frame, constant within each exposure, so the truth is
//! exact under rolling shutter and motion blur).
//! - `RenderOptions::ideal()` (no noise, no blur, no JPEG) and `RenderOptions::default()` (shot
//!   and read noise, PSF, vignetting, background texture, rolling shutter, JPEG q95 4:2:0);
//! - a sub-pixel bias curve: rigid shifts of 0 to 1 px in eighths on ideal frames.
//!
//! `cargo test --release --test checkerboard_renderer -- --nocapture` prints the tables.

#[path = "render_support/mod.rs"]
mod render_common;

use std::collections::BTreeMap;
use std::sync::Arc;

use render_common::{BLACK, Checker, RED, Rings, WHITE};
use shaketrack::geometry::{Camera, Matrix3, Point2, Point3, Pose, Vector3};
use shaketrack::imgproc::FrameView;
use shaketrack::render::{
    Frame, Mount, PlacedTarget, RenderOptions, RenderScene, Renderer, SceneMotion, TargetPattern,
};
use shaketrack::track::Method;
use shaketrack::track::checkerboard::{CheckerboardOptions, CheckerboardTracker};
use shaketrack::track::rings::{RingOptions, RingTracker};

const ROOF_Z: f64 = 20.73;
const CAMERA_Z: f64 = 55.0;

/// Frame `2k` shows roof displacement `steps[k]`: even frames only, so that an exposure
/// (rolling-shutter readout included, 17 ms at 59.94 fps) never straddles a step.
struct StepMotion {
    camera_from_world: Pose,
    steps: Vec<[f64; 2]>,
    rate_hz: f64,
}

impl SceneMotion for StepMotion {
    fn camera_from_world(&self, _t: f64) -> Pose {
        self.camera_from_world
    }
    fn world_from_roof(&self, t: f64) -> Pose {
        let k = ((t * self.rate_hz / 2.0).floor().max(0.0) as usize).min(self.steps.len() - 1);
        let d = self.steps[k];
        Pose::new(
            nalgebra::Rotation3::identity(),
            Vector3::new(d[0], d[1], 0.0),
        )
    }
}

/// Camera 55 m above the platen looking down, tilted 3° about its x axis.
fn camera_pose() -> Pose {
    let down = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    let tilt =
        *nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 3f64.to_radians()).matrix();
    let r = tilt * down;
    let c = Vector3::new(0.0, 0.0, CAMERA_Z);
    Pose::from_matrix(&r, -(r * c))
}

/// (kind, tiles per side or 0 for rings, side in metres, dark colour)
const KINDS: [(&str, usize, f64, [f64; 3]); 7] = [
    ("cb2_bw_20", 2, 0.20, BLACK),
    ("cb2_bw_10", 2, 0.10, BLACK),
    ("cb4_bw_20", 4, 0.20, BLACK),
    ("cb4_rw_20", 4, 0.20, RED),
    ("cb5_bw_20", 5, 0.20, BLACK),
    ("cb4_bw_457", 4, 0.457, BLACK),
    ("ring3_20", 0, 0.20, BLACK),
];

fn targets() -> Vec<PlacedTarget> {
    // Yaws of 7° to 31°: beyond about 35° the refined detector misses some boards (see
    // `refined_detection_over_yaw`).
    targets_with_yaw(|i| (7.0 + 4.0 * i as f64).to_radians())
}

fn targets_with_yaw(yaw: impl Fn(usize) -> f64) -> Vec<PlacedTarget> {
    KINDS
        .iter()
        .enumerate()
        .map(|(i, &(kind, tiles, side, dark))| {
            let pattern: Arc<dyn TargetPattern> = if tiles > 0 {
                Arc::new(Checker {
                    n: tiles,
                    side,
                    dark,
                    light: WHITE,
                    dark_parity: 0,
                })
            } else {
                Arc::new(Rings {
                    side,
                    square: WHITE,
                    discs: vec![
                        (side / 2.0, BLACK),
                        (side / 3.0, WHITE),
                        (side / 6.0, BLACK),
                    ],
                })
            };
            // The 45.7 cm boards are the layout's ground targets (stationary, 55 m away); the
            // others are on the roof. Two rows across the image centre.
            let ground = kind.ends_with("_457");
            PlacedTarget {
                id: kind.into(),
                pattern,
                mount: if ground { Mount::Ground } else { Mount::Roof },
                centre: if ground {
                    [-12.0, 3.0]
                } else {
                    [-1.8 + 0.6 * i as f64, if i % 2 == 0 { 0.35 } else { -0.35 }]
                },
                yaw: yaw(i),
            }
        })
        .collect()
}

struct Sequence {
    frames: Vec<Frame>,
    camera: Camera,
    pose: Pose,
    steps: Vec<[f64; 2]>,
    targets: Vec<PlacedTarget>,
}

impl Sequence {
    fn new(options: RenderOptions, steps: Vec<[f64; 2]>) -> Sequence {
        Sequence::with_targets(options, steps, targets())
    }

    fn with_targets(
        options: RenderOptions,
        steps: Vec<[f64; 2]>,
        targets: Vec<PlacedTarget>,
    ) -> Sequence {
        let mut scene = RenderScene::cd_phase2_empty(7);
        scene.targets = targets;
        let pose = camera_pose();
        let motion = Arc::new(StepMotion {
            camera_from_world: pose,
            steps: steps.clone(),
            rate_hz: options.frame_rate_hz,
        });
        let camera = scene.camera;
        let targets = scene.targets.clone();
        let renderer = Arc::new(Renderer::new(scene, motion, options).unwrap());
        let frames = (0..steps.len())
            .map(|k| Frame::new(renderer.clone(), 2 * k as u64))
            .collect();
        Sequence {
            frames,
            camera,
            pose,
            steps,
            targets,
        }
    }

    /// The exact image of target `i`'s centre in frame `k`.
    fn truth(&self, i: usize, k: usize) -> Point2 {
        let c = self.targets[i].centre;
        let p = match self.targets[i].mount {
            Mount::Ground => Point3::new(c[0], c[1], 0.0),
            _ => {
                let d = self.steps[k];
                Point3::new(c[0] + d[0], c[1] + d[1], ROOF_Z)
            }
        };
        self.camera.project_world(&self.pose, &p).unwrap()
    }

    /// Pixels per metre on the roof at target `i` (from the projection itself).
    fn scale(&self, i: usize) -> f64 {
        let c = self.targets[i].centre;
        let a = self
            .camera
            .project_world(&self.pose, &Point3::new(c[0] - 0.05, c[1], ROOF_Z))
            .unwrap();
        let b = self
            .camera
            .project_world(&self.pose, &Point3::new(c[0] + 0.05, c[1], ROOF_Z))
            .unwrap();
        (b - a).norm() / 0.1
    }

    fn vanishing_line(&self) -> [f64; 3] {
        let k = self.camera.k();
        let l = k.try_inverse().unwrap().transpose()
            * self.pose.rotation.matrix()
            * Vector3::new(0.0, 0.0, 1.0);
        [l[0], l[1], l[2]]
    }
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt()
}

/// Centre errors (pixels) of every frame, per (kind, method): frame 0 detection and tracking
/// until the target is lost, and the number of targets lost.
type Errors = BTreeMap<(String, &'static str), (Vec<f64>, usize)>;

fn errors(seq: &Sequence) -> Errors {
    let mut out = Errors::new();
    let click_off = Point2::new(0.7, -0.4);
    for (i, &(kind, tiles, side, _)) in KINDS.iter().enumerate() {
        let c0 = seq.truth(i, 0);
        let click = Point2::new(c0.x + click_off.x, c0.y + click_off.y);
        for (method, name) in [(Method::Article, "article"), (Method::Refined, "refined")] {
            let (e, lost) = out.entry((kind.to_string(), name)).or_default();
            if tiles > 0 {
                let o = CheckerboardOptions {
                    method,
                    ..Default::default()
                };
                let n = (tiles - 1) * (tiles - 1);
                let mut tr = CheckerboardTracker::init(&seq.frames[0], click, n, o)
                    .unwrap_or_else(|err| panic!("{kind} {name}: {err}"));
                e.push((tr.reference().centre - c0).norm());
                for k in 1..seq.frames.len() {
                    let r = tr.track(&seq.frames[k]);
                    if !r.status.is_tracked() {
                        println!("{kind} {name}: {:?}", r.warning);
                        *lost += 1;
                        break;
                    }
                    e.push((r.centre - seq.truth(i, k)).norm());
                }
            } else {
                let r_px = 0.5 * side * seq.scale(i);
                let radii = [r_px, r_px * 2.0 / 3.0, r_px / 3.0];
                let o = RingOptions {
                    method,
                    ..Default::default()
                };
                let mut tr = RingTracker::init(&seq.frames[0], [click.x, click.y], &radii, o)
                    .unwrap_or_else(|err| panic!("{kind} {name}: {err}"));
                if method == Method::Refined {
                    tr.set_vanishing_line(Some(seq.vanishing_line()));
                }
                let err = |c: [f64; 2], t: Point2| (c[0] - t.x).hypot(c[1] - t.y);
                e.push(err(tr.reference().centre, c0));
                for k in 1..seq.frames.len() {
                    let r = tr.track(&seq.frames[k]);
                    if !r.status.is_tracked() {
                        println!("{kind} {name}: {:?}", r.status);
                        *lost += 1;
                        break;
                    }
                    e.push(err(r.centre, seq.truth(i, k)));
                }
            }
        }
    }
    out
}

/// Roof steps of a few millimetres to two centimetres (0.3-2 px at 9 mm per pixel).
fn steps() -> Vec<[f64; 2]> {
    vec![
        [0.0, 0.0],
        [0.004, 0.0],
        [0.0, 0.007],
        [0.011, -0.006],
        [-0.018, 0.013],
    ]
}

fn print(title: &str, e: &Errors) {
    println!("\n{title}: centre RMS error (px) over frames 0-4 (lost targets)");
    println!("{:<12} {:>13} {:>13}", "kind", "article", "refined");
    let kinds: std::collections::BTreeSet<&String> = e.keys().map(|(k, _)| k).collect();
    for k in kinds {
        let cell = |m: &'static str| {
            let (v, lost) = &e[&(k.clone(), m)];
            format!("{:.4} ({lost})", rms(v))
        };
        println!("{:<12} {:>13} {:>13}", k, cell("article"), cell("refined"));
    }
}

#[test]
fn trackers_on_ideal_renderer_frames() {
    let seq = Sequence::new(RenderOptions::ideal(), steps());
    let e = errors(&seq);
    print("renderer, RenderOptions::ideal()", &e);
    for ((kind, method), (v, lost)) in &e {
        let r = rms(v);
        match *method {
            // Exact area-integrated edges, no noise: the refined methods are at the hundredth
            // of a pixel (measured 0.0014-0.021 px for boards, 0.0011 px for the rings).
            "refined" if kind.starts_with("ring") => assert!(r < 0.01, "{kind}: {r}"),
            "refined" => assert!(r < 0.03, "{kind}: {r}"),
            // The article's centres are pixel-level (Harris maxima, Hough cells).
            _ => assert!(r < 2.0, "{kind} {method}: {r}"),
        }
        if *method == "refined" {
            assert_eq!(*lost, 0, "{kind}");
        }
    }
}

#[test]
fn trackers_on_default_renderer_frames() {
    let seq = Sequence::new(RenderOptions::default(), steps());
    let e = errors(&seq);
    print(
        "renderer, RenderOptions::default() (noise, PSF, texture, JPEG)",
        &e,
    );
    for ((kind, method), (v, lost)) in &e {
        let r = rms(v);
        match *method {
            "refined" => {
                assert!(r < 0.06, "{kind}: {r}");
                assert_eq!(*lost, 0, "{kind}");
            }
            // With the roof texture Harris also ranks texture and outline corners, whose mean
            // is pixels off the centre (measured 0.19-2.5 px); the article's frame-to-frame
            // displacement is what it measures well.
            _ => assert!(r < 5.0, "{kind} {method}: {r}"),
        }
    }
}

/// Sub-pixel bias: the roof shifted by `s` px (s = 0, 1/8, ..., 1) along the image x axis and
/// by s/2 along y; the signed displacement error (measured − true, along the shift) per shift.
#[test]
fn subpixel_shift_bias_curve_on_renderer_frames() {
    let probe = Sequence::new(RenderOptions::ideal(), vec![[0.0, 0.0]]);
    let m_per_px = 1.0 / probe.scale(4);
    // Image x is world X; image y is world −Y (camera looking down).
    let shifts: Vec<f64> = (0..=8).map(|i| i as f64 / 8.0).collect();
    let steps: Vec<[f64; 2]> = shifts
        .iter()
        .map(|s| [s * m_per_px, -0.5 * s * m_per_px])
        .collect();
    let seq = Sequence::new(RenderOptions::ideal(), steps);
    println!("\nsub-pixel bias on ideal renderer frames: displacement error (px) along (1, 0.5)");
    println!("{:<12} {:<8} shifts 0, 1/8, ..., 1 px", "kind", "method");
    let mut worst_refined: f64 = 0.0;
    for (i, &(kind, tiles, _, _)) in KINDS.iter().enumerate() {
        if tiles == 0 || seq.targets[i].mount == Mount::Ground {
            continue;
        }
        let c0 = seq.truth(i, 0);
        for (method, name) in [(Method::Article, "article"), (Method::Refined, "refined")] {
            let o = CheckerboardOptions {
                method,
                ..Default::default()
            };
            let n = (tiles - 1) * (tiles - 1);
            let tr = CheckerboardTracker::init(&seq.frames[0], c0, n, o).unwrap();
            let start = tr.reference().centre;
            let mut line = format!("{kind:<12} {name:<8}");
            for k in 1..seq.frames.len() {
                // Each shift tracked from the reference (a fresh tracker per shift).
                let mut t = tr.clone();
                let r = t.track(&seq.frames[k]);
                assert!(r.status.is_tracked());
                let truth = seq.truth(i, k) - c0;
                let got = r.centre - start;
                let dir = truth / truth.norm();
                let bias = (got - truth).dot(&dir);
                line += &format!(" {bias:+.4}");
                if method == Method::Refined {
                    worst_refined = worst_refined.max((got - truth).norm());
                }
            }
            println!("{line}");
        }
    }
    println!("refined: largest displacement error over the sweep {worst_refined:.4} px");
    // Measured 0.036 px (cb2_bw_20 at 5/8 px: the single-corner board's symmetry disk is the
    // whole target, whose outline has its own phase error).
    assert!(worst_refined < 0.05, "{worst_refined}");
}

#[test]
fn renderer_frames_are_read_through_windows() {
    // The trackers above read the lazy frames through `FrameView`: the frame size is the camera's.
    let seq = Sequence::new(RenderOptions::ideal(), vec![[0.0, 0.0]]);
    assert_eq!(
        (seq.frames[0].width(), seq.frames[0].height()),
        (seq.camera.width as usize, seq.camera.height as usize)
    );
}

/// The refined detector finds every board at every yaw from 0 to 45° (a 4 x 4 board turned
/// 40-45° was missed while its cells were placed from the ROI alone: the ROI loses a tile when
/// the outline's corner tiles melt into the background), each within 0.01 px of its true centre
/// on ideal frames but the single-corner 10 cm board, whose symmetry centre is within 0.025 px.
/// (A 4 x 4 board at 35° had been 0.034 px off: a homography predicted its missing cells from
/// filled ones three of which lay in a row, sent two rows of starts to one junction, and the
/// collapsed lattice still fitted; the cells are now predicted by an affine map and a lattice
/// whose corners coincide is rejected.)
#[test]
fn refined_detection_over_yaw() {
    let (mut worst, mut worst_10cm, mut failures) = (0.0f64, 0.0f64, Vec::new());
    for yaw_deg in (0..=45).step_by(5) {
        let seq = Sequence::with_targets(
            RenderOptions::ideal(),
            vec![[0.0, 0.0]],
            targets_with_yaw(|_| (yaw_deg as f64).to_radians()),
        );
        let mut line = format!("yaw {yaw_deg:>2}:");
        for (i, &(kind, tiles, _, _)) in KINDS.iter().enumerate() {
            if tiles == 0 {
                continue;
            }
            let c0 = seq.truth(i, 0);
            let click = Point2::new(c0.x + 0.7, c0.y - 0.4);
            let o = CheckerboardOptions {
                method: Method::Refined,
                ..Default::default()
            };
            let r = CheckerboardTracker::init(&seq.frames[0], click, (tiles - 1) * (tiles - 1), o);
            line += &match r {
                Ok(t) => {
                    let e = (t.reference().centre - c0).norm();
                    if kind == "cb2_bw_10" {
                        worst_10cm = worst_10cm.max(e);
                    } else {
                        worst = worst.max(e);
                    }
                    format!(" {kind} {e:.4}")
                }
                Err(e) => {
                    failures.push(format!("{kind} at {yaw_deg} deg: {e}"));
                    format!(" {kind} FAIL({e})")
                }
            };
        }
        println!("{line}");
    }
    assert!(failures.is_empty(), "{failures:?}");
    assert!(worst < 0.01, "worst centre error {worst:.4} px");
    assert!(
        worst_10cm < 0.025,
        "worst centre error, 10 cm board {worst_10cm:.4} px"
    );
}

/// A 45.7 cm board on the roof (about 50 px, 71 px across its diagonal) does not fit the
/// article's 51 x 51 coarse ROI once turned, yet both detectors find it at every yaw: the
/// refined ROI grows from the edges the coarse one cuts, and the refined lattice comes from
/// the junctions. The article's centre, the mean of the 9 strongest Harris corners, takes in
/// outline corners of such a large board at some yaws (pixels off, as the article's method is
/// written); the refined centre stays within 0.02 px.
#[test]
fn a_large_roof_board_is_detected_at_every_yaw() {
    let side = 0.457;
    let mut worst = [0.0f64; 2];
    for yaw_deg in (0..=45).step_by(5) {
        let target = PlacedTarget {
            id: "cb4_bw_457_roof".into(),
            pattern: Arc::new(Checker {
                n: 4,
                side,
                dark: BLACK,
                light: WHITE,
                dark_parity: 0,
            }),
            mount: Mount::Roof,
            centre: [0.3, 0.35],
            yaw: (yaw_deg as f64).to_radians(),
        };
        let seq = Sequence::with_targets(RenderOptions::ideal(), vec![[0.0, 0.0]], vec![target]);
        let c0 = seq.truth(0, 0);
        let click = Point2::new(c0.x + 0.7, c0.y - 0.4);
        let mut line = format!("yaw {yaw_deg:>2}:");
        for (m, method) in [Method::Article, Method::Refined].into_iter().enumerate() {
            let o = CheckerboardOptions {
                method,
                ..Default::default()
            };
            let t = CheckerboardTracker::init(&seq.frames[0], click, 9, o)
                .unwrap_or_else(|e| panic!("{method:?} at {yaw_deg} deg: {e}"));
            let e = (t.reference().centre - c0).norm();
            worst[m] = worst[m].max(e);
            line += &format!(" {method:?} {e:.4}");
        }
        println!("{line}");
    }
    // Measured: article up to 3.33 px (25-40 deg), refined up to 0.0102 px.
    assert!(worst[0] < 5.0, "article {:.4} px", worst[0]);
    assert!(worst[1] < 0.02, "refined {:.4} px", worst[1]);
}
