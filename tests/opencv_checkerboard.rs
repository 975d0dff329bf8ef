//! OpenCV 4.6 on the same Mitsuba frames as `tests/mitsuba_checkerboard.rs`:
//! `goodFeaturesToTrack` (Harris, k = 0.04) + `cornerSubPix` in the same 51 x 51 ROI, then
//! `calcOpticalFlowPyrLK` (21 x 21, 3 levels) frame to frame, centre = mean of the corners.
//! Its errors are printed beside ours; ours must be at least as accurate for the refined method.
//! `cargo test --release --features opencv --test opencv_checkerboard -- --nocapture`
#![cfg(feature = "opencv")]

#[path = "checker_support/mod.rs"]
mod common;

use std::collections::BTreeMap;

use common::mitsuba::{click_offset, fixture, rms};
use opencv::core::{Mat, Point2f, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::prelude::*;
use opencv::{imgproc, video};
use shaketrack::geometry::Point2;
use shaketrack::imgproc::ImageF32;
use shaketrack::track::Method;
use shaketrack::track::checkerboard::{CheckerboardOptions, CheckerboardTracker};

fn to_mat(img: &ImageF32) -> Mat {
    let bytes: Vec<u8> = img
        .data()
        .iter()
        .map(|v| (v * 255.0).round().clamp(0.0, 255.0) as u8)
        .collect();
    Mat::new_rows_cols_with_data(img.height() as i32, img.width() as i32, &bytes)
        .expect("mat")
        .try_clone()
        .expect("owned mat")
}

fn criteria(count: i32, eps: f64) -> TermCriteria {
    TermCriteria::new(
        TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
        count,
        eps,
    )
    .expect("criteria")
}

#[derive(Default)]
struct Pool {
    centre0: Vec<f64>,
    centre_track: Vec<f64>,
    displacement_early: Vec<f64>,
    lost: usize,
}

fn mean(v: &Vector<Point2f>, ok: &[bool]) -> Option<Point2> {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for (p, &o) in v.iter().zip(ok) {
        if o {
            sx += p.x as f64;
            sy += p.y as f64;
            n += 1.0;
        }
    }
    (n > 0.0).then(|| Point2::new(sx / n, sy / n))
}

/// OpenCV's pipeline on every checkerboard target.
fn opencv_pools() -> BTreeMap<String, Pool> {
    let fx = fixture();
    let mats: Vec<Mat> = fx.frames.iter().map(to_mat).collect();
    let mut pools: BTreeMap<String, Pool> = BTreeMap::new();
    for (i, t) in fx.targets.iter().enumerate() {
        let pool = pools.entry(t.kind.clone()).or_default();
        let n = (t.tiles - 1) * (t.tiles - 1);
        let (ox, oy) = click_offset(i);
        let (cx, cy) = (
            (t.centre[0].x + ox).round() as i32,
            (t.centre[0].y + oy).round() as i32,
        );
        let roi = Mat::roi(&mats[0], opencv::core::Rect::new(cx - 25, cy - 25, 51, 51))
            .unwrap()
            .try_clone()
            .unwrap();
        let mut corners = Vector::<Point2f>::new();
        imgproc::good_features_to_track(
            &roi,
            &mut corners,
            n as i32,
            0.01,
            2.0,
            &opencv::core::no_array(),
            3,
            true,
            0.04,
        )
        .unwrap();
        if !corners.is_empty() {
            imgproc::corner_sub_pix(
                &roi,
                &mut corners,
                Size::new(2, 2),
                Size::new(-1, -1),
                criteria(40, 0.001),
            )
            .unwrap();
        }
        let mut pts = Vector::<Point2f>::new();
        for p in corners.iter() {
            pts.push(Point2f::new(p.x + (cx - 25) as f32, p.y + (cy - 25) as f32));
        }
        let mut ok = vec![true; pts.len()];
        let c0 = mean(&pts, &ok).expect("corners");
        pool.centre0.push((c0 - t.centre[0]).norm());
        for k in 1..mats.len() {
            let mut next = Vector::<Point2f>::new();
            let mut status = Vector::<u8>::new();
            let mut err = Vector::<f32>::new();
            video::calc_optical_flow_pyr_lk(
                &mats[k - 1],
                &mats[k],
                &pts,
                &mut next,
                &mut status,
                &mut err,
                Size::new(21, 21),
                3,
                criteria(30, 0.01),
                0,
                1e-4,
            )
            .unwrap();
            for (j, s) in status.iter().enumerate() {
                ok[j] = ok[j] && s == 1;
            }
            let Some(c) = mean(&next, &ok) else {
                pool.lost += 1;
                break;
            };
            pool.centre_track.push((c - t.centre[k]).norm());
            if k <= 3 {
                let d = (c - c0) - (t.centre[k] - t.centre[0]);
                pool.displacement_early.push(d.norm());
            }
            pts = next;
        }
    }
    pools
}

/// Our method's centre errors over frames 1-6 per kind.
fn ours(method: Method) -> BTreeMap<String, (f64, f64)> {
    let fx = fixture();
    let mut out: BTreeMap<String, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for (i, t) in fx.targets.iter().enumerate() {
        let (ox, oy) = click_offset(i);
        let click = Point2::new(t.centre[0].x + ox, t.centre[0].y + oy);
        let o = CheckerboardOptions {
            method,
            ..Default::default()
        };
        let mut tr =
            CheckerboardTracker::init(&fx.frames[0], click, (t.tiles - 1) * (t.tiles - 1), o)
                .unwrap();
        let e = out.entry(t.kind.clone()).or_default();
        e.0.push((tr.reference().centre - t.centre[0]).norm());
        for k in 1..fx.frames.len() {
            let r = tr.track(&fx.frames[k]);
            if !r.status.is_tracked() {
                break;
            }
            e.1.push((r.centre - t.centre[k]).norm());
        }
    }
    out.into_iter()
        .map(|(k, (a, b))| (k, (rms(&a), rms(&b))))
        .collect()
}

#[test]
fn opencv_beside_ours_on_mitsuba_frames() {
    let cv = opencv_pools();
    let refined = ours(Method::Refined);
    let article = ours(Method::Article);
    println!(
        "\n{:<12} | {:>9} {:>9} {:>9} {:>5} | {:>9} {:>9} | {:>9} {:>9}",
        "kind", "cv c0", "cv c1-6", "cv d1-3", "lost", "art c0", "art c1-6", "ref c0", "ref c1-6"
    );
    let (mut cv_all, mut ref_all) = (Vec::new(), Vec::new());
    for (k, p) in &cv {
        let (a0, a1) = article[k];
        let (r0, r1) = refined[k];
        println!(
            "{:<12} | {:>9.4} {:>9.4} {:>9.4} {:>5} | {:>9.4} {:>9.4} | {:>9.4} {:>9.4}",
            k,
            rms(&p.centre0),
            rms(&p.centre_track),
            rms(&p.displacement_early),
            p.lost,
            a0,
            a1,
            r0,
            r1
        );
        cv_all.extend(p.centre_track.iter().copied());
        ref_all.push(r1);
        // OpenCV: Harris + cornerSubPix in the ROI lands within a pixel or two of the centre,
        // and its LK over small motions agrees with the anchors measured on these frames
        // (0.026-0.037 px).
        assert!(rms(&p.centre0) < 2.0, "{k}: {}", rms(&p.centre0));
        assert!(
            rms(&p.displacement_early) < 0.1,
            "{k}: {}",
            rms(&p.displacement_early)
        );
        // Ours, refined: at least as accurate as OpenCV for every kind.
        assert!(
            r1 <= rms(&p.centre_track),
            "{k}: {r1} vs {}",
            rms(&p.centre_track)
        );
        assert!(r0 <= rms(&p.centre0), "{k}: {r0} vs {}", rms(&p.centre0));
    }
    println!(
        "OpenCV centres frames 1-6, all kinds: {:.4} px RMS",
        rms(&cv_all)
    );
}
