//! Cross-check under `--features opencv`: `cv::HoughCircles` (HOUGH_GRADIENT and
//! HOUGH_GRADIENT_ALT, OpenCV 4.6) on the same 51 x 51 gray crops of the Mitsuba frames as our
//! trackers, its centre error printed beside ours and asserted in the range measured on these
//! frames (anchor: 0.40 px RMS for HOUGH_GRADIENT, 0.71 px for HOUGH_GRADIENT_ALT).
#![cfg(feature = "opencv")]

#[path = "rings_support/mod.rs"]
mod common;

use common::{RING_TARGETS, coarse_click, frames, ring_radii_px, truth_centre, vanishing_line};
use opencv::core::{CV_8UC1, Mat, Scalar, Vec3f, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use shaketrack::imgproc::FrameView;
use shaketrack::imgproc::ImageF32;
use shaketrack::track::Method;
use shaketrack::track::rings::{RingOptions, RingTracker};

/// The 8-bit gray Mat of an f32 gray crop in [0, 1].
fn to_mat(img: &ImageF32) -> Mat {
    let mut m = Mat::new_rows_cols_with_default(
        img.height() as i32,
        img.width() as i32,
        CV_8UC1,
        Scalar::all(0.0),
    )
    .unwrap();
    for y in 0..img.height() {
        for x in 0..img.width() {
            *m.at_2d_mut::<u8>(y as i32, x as i32).unwrap() =
                (img.get(x, y) * 255.0).round().clamp(0.0, 255.0) as u8;
        }
    }
    m
}

/// HoughCircles' target centre on the 51 x 51 crop centred on `roi_centre`: the mean of the
/// centres of the circles it returns (frame pixels), or None.
fn opencv_centre(
    frame: &impl FrameView,
    roi_centre: [f64; 2],
    radii: &[f64; 3],
    alt: bool,
) -> Option<[f64; 2]> {
    let x0 = roi_centre[0].round() as isize - 25;
    let y0 = roi_centre[1].round() as isize - 25;
    let crop = frame.crop(x0, y0, 51, 51);
    let raw = to_mat(&crop);
    // The OpenCV tutorial's pre-smoothing (HoughCircles documentation: "usually the function
    // detects the centers well" after a Gaussian blur).
    let mut src = Mat::default();
    imgproc::gaussian_blur(
        &raw,
        &mut src,
        opencv::core::Size::new(5, 5),
        1.0,
        1.0,
        opencv::core::BORDER_DEFAULT,
    )
    .unwrap();
    let mut circles: Vector<Vec3f> = Vector::new();
    // HOUGH_GRADIENT: minDist 5 px, Canny high threshold 100, accumulator threshold 10, the
    // returned circle nearest the ROI centre; HOUGH_GRADIENT_ALT: minDist 1 px, perfectness 0.8,
    // the mean of the circles near the ROI centre.
    let (method, min_dist, p1, p2) = if alt {
        (imgproc::HOUGH_GRADIENT_ALT, 1.0, 300.0, 0.8)
    } else {
        (imgproc::HOUGH_GRADIENT, 5.0, 100.0, 10.0)
    };
    imgproc::hough_circles(
        &src,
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
    if std::env::var("CV_DEBUG").is_ok() {
        eprintln!("{alt} {:?}", circles.to_vec());
    }
    if circles.is_empty() {
        return None;
    }
    // Circles near the ROI centre (the target's own).
    let near: Vec<Vec3f> = circles
        .iter()
        .filter(|c| ((c[0] - 25.0).powi(2) + (c[1] - 25.0).powi(2)).sqrt() < 8.0)
        .collect();
    let d = |c: &Vec3f| (c[0] - 25.0).powi(2) + (c[1] - 25.0).powi(2);
    let use_: Vec<Vec3f> = if alt {
        near.clone()
    } else {
        near.iter()
            .min_by(|a, b| d(a).total_cmp(&d(b)))
            .into_iter()
            .copied()
            .collect()
    };
    if use_.is_empty() {
        return None;
    }
    let n = use_.len() as f64;
    let sx: f64 = use_.iter().map(|c| c[0] as f64).sum();
    let sy: f64 = use_.iter().map(|c| c[1] as f64).sum();
    Some([x0 as f64 + sx / n, y0 as f64 + sy / n])
}

fn rms(e: &[f64]) -> f64 {
    (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt()
}

#[test]
fn hough_circles_beside_our_ring_trackers() {
    let fr = frames();
    let (mut e_cv, mut e_alt, mut e_art, mut e_ref) = (vec![], vec![], vec![], vec![]);
    let mut miss_cv = 0;
    for id in RING_TARGETS {
        let radii = ring_radii_px(id);
        let mut art = RingTracker::init(
            &fr[0],
            coarse_click(id),
            &radii,
            RingOptions {
                method: Method::Article,
                ..Default::default()
            },
        )
        .unwrap();
        let mut refd =
            RingTracker::init(&fr[0], coarse_click(id), &radii, RingOptions::default()).unwrap();
        refd.set_vanishing_line(Some(vanishing_line(0)));
        let mut prev_art = art.reference().centre;
        let err = |c: [f64; 2], k: usize| {
            let g = truth_centre(k, id);
            (c[0] - g[0]).hypot(c[1] - g[1])
        };
        e_art.push(err(prev_art, 0));
        e_ref.push(err(refd.track(&fr[0]).centre, 0));
        for (k, f) in fr.iter().enumerate() {
            if k > 0 {
                let a = art.track(f);
                e_art.push(err(a.centre, k));
                e_ref.push(err(refd.track(f).centre, k));
                prev_art = a.centre;
            }
            // OpenCV detects, it does not track: its 51 x 51 crop is centred on the truth off by
            // the same (1.3, -0.8) px as our initial click, in every frame.
            let g = truth_centre(k, id);
            let roi = [g[0] + 1.3, g[1] - 0.8];
            match opencv_centre(f, roi, &radii, false) {
                Some(c) => e_cv.push(err(c, k)),
                None => miss_cv += 1,
            }
            if let Some(c) = opencv_centre(f, roi, &radii, true) {
                e_alt.push(err(c, k));
            }
        }
        let _ = prev_art;
    }
    println!("centre error RMS over 3 ring targets x 7 Mitsuba frames (px):");
    println!(
        "  cv::HoughCircles HOUGH_GRADIENT      {:.4} ({} of 21 found)",
        rms(&e_cv),
        21 - miss_cv
    );
    println!(
        "  cv::HoughCircles HOUGH_GRADIENT_ALT  {:.4} ({} of 21 found)",
        rms(&e_alt),
        e_alt.len()
    );
    println!("  ours, article Hough (§3.2)           {:.4}", rms(&e_art));
    println!("  ours, refined (ellipse fits)         {:.4}", rms(&e_ref));
    // HOUGH_GRADIENT reports accumulator-cell centres (dp = 1: x + 0.5), so it cannot do better
    // than about 0.4 px; measured before on these frames: 0.40 px (parameters not recorded).
    let cv = rms(&e_cv);
    assert!(
        (0.2..1.5).contains(&cv),
        "HoughCircles RMS {cv} outside the expected range"
    );
    assert!(e_alt.len() >= 15 && (0.2..1.5).contains(&rms(&e_alt)));
    assert!(rms(&e_art) < 0.5 && rms(&e_art) < cv * 1.2);
    assert!(rms(&e_ref) < cv / 20.0);
}
