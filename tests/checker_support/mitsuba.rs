//! The Mitsuba roof fixture (`tests/fixtures/mitsuba-roof-7/`): frames loaded once per test
//! binary, and the exact truth of every checkerboard target.

use std::path::PathBuf;
use std::sync::OnceLock;

use shaketrack::geometry::Point2;
use shaketrack::imgproc::{GrayConversion, ImageF32, load_gray};

/// One checkerboard target of the fixture.
#[derive(Debug, Clone)]
pub struct Target {
    /// `R00`..`G07`.
    pub id: String,
    /// `cb4_bw_20` etc.
    pub kind: String,
    /// Tiles per side.
    pub tiles: usize,
    /// Projected centre per frame.
    pub centre: Vec<Point2>,
    /// Projected interior corners per frame.
    pub interior: Vec<Vec<Point2>>,
    /// Projected outer corners per frame.
    pub outer: Vec<Vec<Point2>>,
}

/// Frames and targets.
pub struct Fixture {
    /// Gray frames (MATLAB rgb2gray weights), 0..=6.
    pub frames: Vec<ImageF32>,
    /// The 35 checkerboard targets.
    pub targets: Vec<Target>,
}

pub fn dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/mitsuba-roof-7"
    ))
}

fn pt(v: &serde_json::Value) -> Point2 {
    Point2::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap())
}

fn pts(v: &serde_json::Value) -> Vec<Point2> {
    v.as_array().unwrap().iter().map(pt).collect()
}

/// The fixture, loaded once.
pub fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let path = dir().join("fixture.json");
        let text = std::fs::read_to_string(&path).expect("fixture.json");
        let j: serde_json::Value = serde_json::from_str(&text).expect("fixture.json parses");
        let frames_j = j["frames"].as_array().unwrap();
        let frames: Vec<ImageF32> = std::thread::scope(|s| {
            let hs: Vec<_> = frames_j
                .iter()
                .map(|f| {
                    let file = dir().join(f["file"].as_str().unwrap());
                    s.spawn(move || load_gray(&file, GrayConversion::Rec601Gamma).unwrap())
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let mut targets = Vec::new();
        for t in j["targets"].as_array().unwrap() {
            if t["pattern"].as_str() != Some("checker") {
                continue;
            }
            let id = t["id"].as_str().unwrap().to_string();
            let per = |key: &str| -> Vec<serde_json::Value> {
                frames_j
                    .iter()
                    .map(|f| f["targets"][&id][key].clone())
                    .collect()
            };
            targets.push(Target {
                kind: t["kind"].as_str().unwrap().to_string(),
                tiles: t["tiles"].as_u64().unwrap() as usize,
                centre: per("centre_px").iter().map(pt).collect(),
                interior: per("interior_corners_px").iter().map(pts).collect(),
                outer: per("outer_corners_px").iter().map(pts).collect(),
                id,
            });
        }
        Fixture { frames, targets }
    })
}

/// Root mean square of distances.
pub fn rms(d: &[f64]) -> f64 {
    if d.is_empty() {
        return f64::NAN;
    }
    (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt()
}

/// Distance from each detected point to the nearest truth point.
pub fn nearest_errors(found: &[Point2], truth: &[Point2]) -> Vec<f64> {
    found
        .iter()
        .filter(|p| p.x.is_finite())
        .map(|p| {
            truth
                .iter()
                .map(|q| (p - q).norm())
                .fold(f64::MAX, f64::min)
        })
        .collect()
}

/// A deterministic "user click" offset of up to ±3 px from the true centre, per target index.
pub fn click_offset(i: usize) -> (f64, f64) {
    let a = (i as f64 * 2.399_963).sin() * 3.0;
    let b = (i as f64 * 1.618_034).cos() * 3.0;
    (a.round(), b.round())
}
