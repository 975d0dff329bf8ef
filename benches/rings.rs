//! Per-target, per-frame cost of the ring trackers on the Mitsuba frames (target R28, alternating
//! frames 0 and 1), both methods, and `cv::HoughCircles` on the same 51 x 51 crop under
//! `--features opencv`. Each figure includes reading the ROI from the 8-bit sRGB frame and its
//! gray conversion. Run: `cargo bench --bench rings -- --quick` (add `--features opencv`).

#[path = "../tests/rings_support/mod.rs"]
mod common;

use common::{coarse_click, frames, ring_radii_px, vanishing_line};
use criterion::{Criterion, criterion_group, criterion_main};
use shaketrack::track::Method;
use shaketrack::track::rings::{RingFit, RingOptions, RingTracker};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let fr = frames();
    let id = "R28";
    let radii = ring_radii_px(id);
    for (name, opts) in [
        (
            "rings/article_hough",
            RingOptions {
                method: Method::Article,
                ..Default::default()
            },
        ),
        ("rings/refined_edge_points", RingOptions::default()),
        (
            "rings/refined_dual_conic",
            RingOptions {
                ring_fit: RingFit::DualConic,
                ..Default::default()
            },
        ),
    ] {
        let mut t = RingTracker::init(&fr[0], coarse_click(id), &radii, opts).unwrap();
        if opts.method == Method::Refined {
            t.set_vanishing_line(Some(vanishing_line(0)));
        }
        let mut k = 0usize;
        c.bench_function(name, |b| {
            b.iter(|| {
                k += 1;
                let m = t.track(&fr[k % 2]);
                assert!(m.status.is_tracked());
                black_box(m.centre)
            })
        });
    }
    #[cfg(feature = "opencv")]
    {
        use opencv::core::{CV_8UC1, Mat, Scalar, Vec3f, Vector};
        use opencv::imgproc;
        use opencv::prelude::*;
        use shaketrack::imgproc::FrameView;
        let centre = coarse_click(id);
        let (x0, y0) = (
            centre[0].round() as isize - 25,
            centre[1].round() as isize - 25,
        );
        for (name, method, min_dist, p1, p2) in [
            (
                "rings/opencv_hough_gradient",
                imgproc::HOUGH_GRADIENT,
                20.0,
                100.0,
                10.0,
            ),
            (
                "rings/opencv_hough_gradient_alt",
                imgproc::HOUGH_GRADIENT_ALT,
                1.0,
                300.0,
                0.8,
            ),
        ] {
            let mut k = 0usize;
            c.bench_function(name, |b| {
                b.iter(|| {
                    k += 1;
                    let crop = fr[k % 2].crop(x0, y0, 51, 51);
                    let mut m =
                        Mat::new_rows_cols_with_default(51, 51, CV_8UC1, Scalar::all(0.0)).unwrap();
                    for y in 0..51 {
                        for x in 0..51 {
                            *m.at_2d_mut::<u8>(y as i32, x as i32).unwrap() =
                                (crop.get(x, y) * 255.0).round() as u8;
                        }
                    }
                    let mut circles: Vector<Vec3f> = Vector::new();
                    imgproc::hough_circles(
                        &m,
                        &mut circles,
                        method,
                        1.0,
                        min_dist,
                        p1,
                        p2,
                        (radii[2] - 2.0).floor() as i32,
                        (radii[0] + 2.0).ceil() as i32,
                    )
                    .unwrap();
                    black_box(circles.len())
                })
            });
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
