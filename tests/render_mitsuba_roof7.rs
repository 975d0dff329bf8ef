//! Our renderer against the independent Mitsuba 3 set in `tests/fixtures/mitsuba-roof-7/`
//! (7 4K frames, 64 spp stratified, box filter, sun only): the crops around all 38 targets.
//! Checks RMS per pixel (fraction of full scale) and each target's intensity centroid, and the
//! whole frames.

#[path = "render_support/mod.rs"]
mod common;

use std::sync::Arc;

use common::{ROOF7_DIR, arr, contrast_centroid, roof7_motion, roof7_scene};
use shaketrack::render::{Frame, RenderOptions, Renderer, rgb2gray};

#[test]
fn matches_the_independent_mitsuba_frames() {
    let (fx, scene) = roof7_scene();
    let frames: Vec<usize> = match std::env::var("ROOF7_FRAMES") {
        Ok(s) => s.split(',').map(|v| v.parse().unwrap()).collect(),
        Err(_) => (0..7).collect(),
    };
    let mut worst_rms: f64 = 0.0;
    let mut worst_c: f64 = 0.0;
    let (mut sum_sq, mut n_px) = (0.0, 0usize);
    let mut lines = Vec::new();
    let (mut bias_x, mut bias_y, mut n_t) = (0.0, 0.0, 0usize);
    for fi in frames {
        let f = &fx["frames"][fi];
        let motion = roof7_motion(&fx, fi);
        let renderer =
            Arc::new(Renderer::new(scene.clone(), motion, RenderOptions::ideal()).unwrap());
        let frame = Frame::new(renderer, fi as u64);
        let png = image::open(format!("{ROOF7_DIR}/{}", f["file"].as_str().unwrap()))
            .unwrap()
            .to_rgb8();
        for (id, tv) in f["targets"].as_object().unwrap() {
            let corners: Vec<Vec<f64>> = tv["outer_corners_px"]
                .as_array()
                .unwrap()
                .iter()
                .map(arr)
                .collect();
            let xmin = corners
                .iter()
                .map(|c| c[0])
                .fold(f64::MAX, f64::min)
                .floor() as isize
                - 5;
            let xmax = corners.iter().map(|c| c[0]).fold(f64::MIN, f64::max).ceil() as isize + 5;
            let ymin = corners
                .iter()
                .map(|c| c[1])
                .fold(f64::MAX, f64::min)
                .floor() as isize
                - 5;
            let ymax = corners.iter().map(|c| c[1]).fold(f64::MIN, f64::max).ceil() as isize + 5;
            let (w, h) = ((xmax - xmin) as usize, (ymax - ymin) as usize);
            let ours = frame.crop_rgb(xmin, ymin, w, h);
            let mut se = 0.0;
            let (mut go, mut gm) = (Vec::new(), Vec::new());
            for y in 0..h {
                for x in 0..w {
                    let a = ours[y * w + x];
                    let b = png
                        .get_pixel((xmin + x as isize) as u32, (ymin + y as isize) as u32)
                        .0;
                    for c in 0..3 {
                        se += ((f64::from(a[c]) - f64::from(b[c])) / 255.0).powi(2);
                    }
                    go.push(f64::from(rgb2gray(a)));
                    gm.push(f64::from(rgb2gray(b)));
                }
            }
            sum_sq += se;
            n_px += 3 * w * h;
            let rms = (se / (3 * w * h) as f64).sqrt();
            let co = contrast_centroid(&go, w, h, xmin as f64, ymin as f64);
            let cm = contrast_centroid(&gm, w, h, xmin as f64, ymin as f64);
            let dc = ((co.0 - cm.0).powi(2) + (co.1 - cm.1).powi(2)).sqrt();
            bias_x += co.0 - cm.0;
            bias_y += co.1 - cm.1;
            n_t += 1;
            worst_rms = worst_rms.max(rms);
            worst_c = worst_c.max(dc);
            lines.push(format!(
                "frame {fi} {id}: rms {:.3} %, centroid diff {:.4} px ({:+.4}, {:+.4})",
                100.0 * rms,
                dc,
                co.0 - cm.0,
                co.1 - cm.1
            ));
        }
    }
    let total = (sum_sq / n_px as f64).sqrt();
    let (bx, by) = (bias_x / n_t as f64, bias_y / n_t as f64);
    println!(
        "{}\noverall rms {:.3} %, worst target rms {:.3} %, worst centroid {:.4} px, mean centroid difference ({bx:+.5}, {by:+.5}) px over {n_t} crops",
        lines.join("\n"),
        100.0 * total,
        100.0 * worst_rms,
        worst_c
    );
    assert!(worst_rms < 0.01, "worst rms {worst_rms}");
    // The reference is 64-spp stratified and 8-bit: its edge pixels carry Monte-Carlo and
    // quantisation error (flat areas are exact), which moves a single crop's centroid by about
    // 0.01 px. Systematic agreement (conventions, geometry) is the mean over all crops; the
    // per-crop bound is the reference's own noise level. The 0.005 px per-target check runs
    // against the 1024-spp 16-bit fixtures in `render_fixtures.rs`.
    assert!(
        bx.abs() < 0.003 && by.abs() < 0.003,
        "systematic centroid offset ({bx}, {by}) px"
    );
    assert!(worst_c < 0.05, "worst centroid difference {worst_c} px");
}

/// Whole frames, not only the crops: the ground, the roof, its silhouette and wherever the
/// building's shadow would show. The fixture's sun (78° up) throws the building's shadow 3.1 m
/// north-west, under the roof in the image, and both renderers must agree that none of it shows.
#[test]
fn whole_frames_match_the_independent_mitsuba_frames() {
    let (fx, scene) = roof7_scene();
    for fi in [0usize, 6] {
        let f = &fx["frames"][fi];
        let motion = roof7_motion(&fx, fi);
        let renderer =
            Arc::new(Renderer::new(scene.clone(), motion, RenderOptions::ideal()).unwrap());
        let ours = Frame::new(renderer, fi as u64).rgb8();
        let theirs = image::open(format!("{ROOF7_DIR}/{}", f["file"].as_str().unwrap()))
            .unwrap()
            .to_rgb8();
        assert_eq!(ours.dimensions(), theirs.dimensions());
        let (mut se, mut n, mut far) = (0.0f64, 0usize, 0usize);
        for (a, b) in ours.pixels().zip(theirs.pixels()) {
            let mut worst = 0i32;
            for c in 0..3 {
                let d = i32::from(a.0[c]) - i32::from(b.0[c]);
                se += (f64::from(d) / 255.0).powi(2);
                worst = worst.max(d.abs());
            }
            n += 3;
            if worst > 3 {
                far += 1;
            }
        }
        let rms = (se / n as f64).sqrt();
        let share_far = far as f64 / (n / 3) as f64;
        println!(
            "frame {fi}: whole-frame rms {:.4} %, {far} pixels ({:.4} %) more than 3 levels apart",
            100.0 * rms,
            100.0 * share_far
        );
        // Measured 0.047 % and 0.036 % (the roof's silhouette pixels, split 4 x 4 in ours).
        assert!(rms < 0.0008, "frame {fi}: rms {rms}");
        assert!(
            share_far < 0.0006,
            "frame {fi}: {far} pixels more than 3 levels apart"
        );
    }
}
