//! The checkerboard trackers run over every checkerboard of the Mitsuba roof fixture, their
//! errors pooled per pattern kind (`tests/mitsuba_checkerboard.rs` and the example
//! `mitsuba_checkerboard_diagnostics`).

use std::collections::BTreeMap;

use super::mitsuba::{Fixture, click_offset, nearest_errors, rms};
use shaketrack::geometry::Point2;
use shaketrack::imgproc::FrameView;
use shaketrack::track::checkerboard::{CheckerboardOptions, CheckerboardTracker};

/// Errors of one configuration, pooled per pattern kind.
#[derive(Default, Debug)]
pub struct Pool {
    /// Frame 0: each detected corner's distance to the nearest true corner, px.
    pub corners0: Vec<f64>,
    /// Frame 0: each board's centre error, px.
    pub centre0: Vec<f64>,
    /// Frames 1-6: each tracked centre's error, px.
    pub centre_track: Vec<f64>,
    /// Frames 1-6: each displacement's error (tracked minus true motion since frame 0), px.
    pub displacement: Vec<f64>,
    /// Displacement errors in frames 1-3 (inter-frame motion under 2.6 px).
    pub displacement_early: Vec<f64>,
    /// Boards lost before frame 6.
    pub lost: usize,
    /// Boards whose tracker could not start in frame 0.
    pub failed_init: usize,
}

/// Runs every checkerboard target through `options`; `n_of` picks N from the tiles per side.
pub fn run(
    fx: &Fixture,
    options: &CheckerboardOptions,
    n_of: impl Fn(usize) -> usize,
) -> BTreeMap<String, Pool> {
    let frames: Vec<&dyn FrameView> = fx.frames.iter().map(|f| f as &dyn FrameView).collect();
    run_on(fx, &frames, options, n_of)
}

/// [`run`] on other frames of the same scene (the fixture's truth).
pub fn run_on(
    fx: &Fixture,
    frames: &[&dyn FrameView],
    options: &CheckerboardOptions,
    n_of: impl Fn(usize) -> usize,
) -> BTreeMap<String, Pool> {
    let mut pools: BTreeMap<String, Pool> = BTreeMap::new();
    for (i, t) in fx.targets.iter().enumerate() {
        let pool = pools.entry(t.kind.clone()).or_default();
        let (ox, oy) = click_offset(i);
        let click = Point2::new(t.centre[0].x + ox, t.centre[0].y + oy);
        let n = n_of(t.tiles);
        let mut tr = match CheckerboardTracker::init(frames[0], click, n, options.clone()) {
            Ok(tr) => tr,
            Err(e) => {
                eprintln!("{} {}: init failed: {e}", t.id, t.kind);
                pool.failed_init += 1;
                continue;
            }
        };
        let det = tr.reference().clone();
        // Truth corners: interior ones, plus (for N beyond them: the article's 2-tile convention)
        // the outer corners and the edge midpoints.
        let mut truth0 = t.interior[0].clone();
        if n > truth0.len() {
            let oc = &t.outer[0];
            for k in 0..4 {
                truth0.push(oc[k]);
                truth0.push(Point2::from((oc[k].coords + oc[(k + 1) % 4].coords) / 2.0));
            }
        }
        pool.corners0.extend(nearest_errors(&det.corners, &truth0));
        pool.centre0.push((det.centre - t.centre[0]).norm());
        for (k, frame) in frames.iter().enumerate().skip(1) {
            let r = tr.track(*frame);
            if !r.status.is_tracked() {
                assert!(r.centre.x.is_nan() && r.warning.is_some());
                pool.lost += 1;
                eprintln!("{} {}: {:?}", t.id, t.kind, r.warning);
                break;
            }
            pool.centre_track.push((r.centre - t.centre[k]).norm());
            let d = (r.centre - det.centre) - (t.centre[k] - t.centre[0]);
            pool.displacement.push(d.norm());
            if k <= 3 {
                pool.displacement_early.push(d.norm());
            }
        }
    }
    pools
}

pub fn print(name: &str, pools: &BTreeMap<String, Pool>) {
    println!("\n{name}");
    println!(
        "{:<12} {:>10} {:>10} {:>12} {:>12} {:>5} {:>5}",
        "kind", "corners0", "centre0", "centre1-6", "displ1-6", "lost", "fail"
    );
    for (k, p) in pools {
        println!(
            "{:<12} {:>10.4} {:>10.4} {:>12.4} {:>12.4} {:>5} {:>5}",
            k,
            rms(&p.corners0),
            rms(&p.centre0),
            rms(&p.centre_track),
            rms(&p.displacement),
            p.lost,
            p.failed_init
        );
    }
    let all = |f: fn(&Pool) -> &Vec<f64>| {
        rms(&pools
            .values()
            .flat_map(|p| f(p).clone())
            .collect::<Vec<_>>())
    };
    println!(
        "{:<12} {:>10.4} {:>10.4} {:>12.4} {:>12.4}",
        "all",
        all(|p| &p.corners0),
        all(|p| &p.centre0),
        all(|p| &p.centre_track),
        all(|p| &p.displacement)
    );
}

pub fn interior(tiles: usize) -> usize {
    (tiles - 1) * (tiles - 1)
}
