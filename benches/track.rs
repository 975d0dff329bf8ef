//! Per-frame cost of tracking 38 checkerboard targets on the Mitsuba frames
//! (`../shared/fixtures/mitsuba-roof-7/`: its 35 checkerboards plus the first three cb5 boards
//! again, for the 38 targets of the CD Phase II layout), one thread:
//! - `article`: crop + pyramid + pyramidal KLT (21 x 21, 3 levels) with the forward-backward
//!   check, frame 0 -> 1;
//! - `article_no_fb`: the same without the backward pass (what OpenCV's call does);
//! - `refined`: template search + symmetry corners + lattice fit;
//! - `opencv_lk` (with `--features opencv`): `calcOpticalFlowPyrLK` (21 x 21, 3 levels) on
//!   the same windows (gray 8-bit crops prepared outside the timing), `setNumThreads(1)`.
//!
//! `cargo bench --bench track -- --quick` (add `--features opencv` for OpenCV beside).

use std::path::PathBuf;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use shaketrack::geometry::Point2;
use shaketrack::imgproc::{GrayConversion, ImageF32, load_gray};
use shaketrack::track::Method;
use shaketrack::track::checkerboard::{CheckerboardOptions, CheckerboardTracker};
use shaketrack::track::klt::KltOptions;

struct Setup {
    frames: Vec<ImageF32>,
    /// (initial centre, interior corners) per target.
    targets: Vec<(Point2, usize)>,
}

fn setup() -> Setup {
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/fixtures/mitsuba-roof-7"
    ));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("fixture.json")).unwrap()).unwrap();
    let frames = (0..2)
        .map(|k| {
            load_gray(
                &dir.join(format!("frame_{k:02}.png")),
                GrayConversion::Rec601Gamma,
            )
            .unwrap()
        })
        .collect();
    let mut targets = Vec::new();
    for t in j["targets"].as_array().unwrap() {
        if t["pattern"].as_str() != Some("checker") {
            continue;
        }
        let id = t["id"].as_str().unwrap();
        let c = &j["frames"][0]["targets"][id]["centre_px"];
        let tiles = t["tiles"].as_u64().unwrap() as usize;
        targets.push((
            Point2::new(c[0].as_f64().unwrap(), c[1].as_f64().unwrap()),
            (tiles - 1) * (tiles - 1),
        ));
    }
    let extra: Vec<_> = targets
        .iter()
        .filter(|t| t.1 == 16)
        .take(3)
        .cloned()
        .collect();
    targets.extend(extra);
    assert_eq!(targets.len(), 38);
    Setup { frames, targets }
}

fn trackers(s: &Setup, o: &CheckerboardOptions) -> Vec<CheckerboardTracker> {
    s.targets
        .iter()
        .map(|&(c, n)| CheckerboardTracker::init(&s.frames[0], c, n, o.clone()).unwrap())
        .collect()
}

fn bench(c: &mut Criterion) {
    let s = setup();
    let mut g = c.benchmark_group("track_38_targets_per_frame");
    for (name, o) in [
        ("article", CheckerboardOptions::default()),
        (
            "article_no_fb",
            CheckerboardOptions {
                klt: KltOptions {
                    forward_backward_px: None,
                    ..Default::default()
                },
                ..Default::default()
            },
        ),
        (
            "refined",
            CheckerboardOptions {
                method: Method::Refined,
                ..Default::default()
            },
        ),
    ] {
        let base = trackers(&s, &o);
        g.bench_function(name, |b| {
            b.iter_batched(
                || base.clone(),
                |mut ts| {
                    for t in &mut ts {
                        std::hint::black_box(t.track(&s.frames[1]));
                    }
                    ts
                },
                BatchSize::SmallInput,
            )
        });
    }
    #[cfg(feature = "opencv")]
    opencv_lk(&mut g, &s);
    g.finish();
}

#[cfg(feature = "opencv")]
fn opencv_lk(g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>, s: &Setup) {
    use opencv::core::{Mat, Point2f, Size, TermCriteria, TermCriteria_Type, Vector};
    use opencv::prelude::*;
    opencv::core::set_num_threads(1).unwrap();
    let to_mat = |img: &ImageF32| {
        let b: Vec<u8> = img
            .data()
            .iter()
            .map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8)
            .collect();
        Mat::new_rows_cols_with_data(img.height() as i32, img.width() as i32, &b)
            .unwrap()
            .try_clone()
            .unwrap()
    };
    // The same windows our article tracker reads: corners' box + 40 px.
    let o = CheckerboardOptions::default();
    let mut jobs = Vec::new();
    for t in trackers(s, &o) {
        let pts = &t.reference().corners;
        let (x0, y0) = pts
            .iter()
            .fold((f64::MAX, f64::MAX), |a, p| (a.0.min(p.x), a.1.min(p.y)));
        let (x1, y1) = pts
            .iter()
            .fold((f64::MIN, f64::MIN), |a, p| (a.0.max(p.x), a.1.max(p.y)));
        let (ox, oy) = (x0.floor() as isize - 40, y0.floor() as isize - 40);
        let (w, h) = (
            (x1.ceil() as isize + 40 - ox + 1) as usize,
            (y1.ceil() as isize + 40 - oy + 1) as usize,
        );
        let a = to_mat(&s.frames[0].crop(ox, oy, w, h));
        let b = to_mat(&s.frames[1].crop(ox, oy, w, h));
        let mut v = Vector::<Point2f>::new();
        for p in pts {
            v.push(Point2f::new(
                (p.x - ox as f64) as f32,
                (p.y - oy as f64) as f32,
            ));
        }
        jobs.push((a, b, v));
    }
    let crit = TermCriteria::new(
        TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
        30,
        0.01,
    )
    .unwrap();
    g.bench_function("opencv_lk", |bch| {
        bch.iter(|| {
            for (a, b, v) in &jobs {
                let mut next = Vector::<Point2f>::new();
                let mut st = Vector::<u8>::new();
                let mut err = Vector::<f32>::new();
                opencv::video::calc_optical_flow_pyr_lk(
                    a,
                    b,
                    v,
                    &mut next,
                    &mut st,
                    &mut err,
                    Size::new(21, 21),
                    3,
                    crit,
                    0,
                    1e-4,
                )
                .unwrap();
                std::hint::black_box(&next);
            }
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
