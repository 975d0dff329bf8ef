//! Ring-target centres on the independent Mitsuba 3 frames (`tests/fixtures/mitsuba-roof-7`),
//! against the exact projected centres of the fixture, for both methods.

#[path = "rings_support/mod.rs"]
mod common;

use common::{
    RING_TARGETS, coarse_click, exact_ellipse_centre, frames, ring_radii_px, truth_centre,
    vanishing_line,
};
use shaketrack::track::Method;
use shaketrack::track::rings::{RingOptions, RingTracker};

/// Per target, per frame, the centre error `[dx, dy]` tracking frames 0..6 in order.
fn errors(options: RingOptions) -> Vec<Vec<[f64; 2]>> {
    errors_with_line(options, None)
}

/// As [`errors`], with the vanishing line set on each tracker after `init`; frame 0 is then
/// measured again by tracking it (so it too uses the line).
fn errors_with_line(options: RingOptions, line: Option<[f64; 3]>) -> Vec<Vec<[f64; 2]>> {
    let fr = frames();
    RING_TARGETS
        .iter()
        .map(|id| {
            let mut t = RingTracker::init(&fr[0], coarse_click(id), &ring_radii_px(id), options)
                .unwrap_or_else(|e| panic!("{id}: {e}"));
            t.set_vanishing_line(line);
            let mut out = Vec::new();
            let c = if line.is_some() {
                // Frame 0 again, now with the line (the tracker's frame counter moves on).
                t.track(&fr[0]).centre
            } else {
                t.reference().centre
            };
            let g = truth_centre(0, id);
            out.push([c[0] - g[0], c[1] - g[1]]);
            for (k, f) in fr.iter().enumerate().skip(1) {
                let m = t.track(f);
                assert!(m.status.is_tracked(), "{id} frame {k}: {:?}", m.status);
                let g = truth_centre(k, id);
                out.push([m.centre[0] - g[0], m.centre[1] - g[1]]);
            }
            out
        })
        .collect()
}

fn rms(e: &[Vec<[f64; 2]>]) -> f64 {
    let all: Vec<f64> = e
        .iter()
        .flatten()
        .map(|d| d[0] * d[0] + d[1] * d[1])
        .collect();
    (all.iter().sum::<f64>() / all.len() as f64).sqrt()
}

fn table(name: &str, e: &[Vec<[f64; 2]>]) {
    for (id, row) in RING_TARGETS.iter().zip(e) {
        let cells: Vec<String> = row
            .iter()
            .map(|d| format!("{:.4}", d[0].hypot(d[1])))
            .collect();
        println!("{name:<22} {id}  |e| per frame 0..6: {}", cells.join(" "));
    }
    println!("{name:<22} RMS over 3 targets x 7 frames: {:.4} px", rms(e));
}

#[test]
fn perspective_offset_of_the_ellipse_centres_is_small_here() {
    // The exact offset of the image-ellipse centre from the projected centre, per ring, for the
    // record: it is what the perspective correction removes.
    let mut worst: f64 = 0.0;
    for id in RING_TARGETS {
        let g = truth_centre(0, id);
        let offs: Vec<String> = [0.1, 0.2 / 3.0, 0.1 / 3.0]
            .iter()
            .map(|&rho| {
                let e = exact_ellipse_centre(0, id, rho);
                let d = (e[0] - g[0]).hypot(e[1] - g[1]);
                worst = worst.max(d);
                format!("{d:.5}")
            })
            .collect();
        println!(
            "{id} exact ellipse-centre offset (outer, middle, inner), px: {}",
            offs.join(" ")
        );
    }
    // Small (a camera looking almost straight down at 20 m), but not zero.
    assert!(worst > 1e-4 && worst < 0.02, "{worst}");
}

#[test]
fn refined_ring_centres_are_within_a_hundredth_of_a_pixel() {
    let opts = RingOptions {
        method: Method::Refined,
        ..Default::default()
    };
    // The pipeline's case: the vanishing line of the roof plane from the reference frame's pose.
    let e = errors_with_line(opts, Some(vanishing_line(0)));
    table("refined (pose line)", &e);
    let r = rms(&e);
    assert!(r <= 0.01, "refined RMS {r} px");
    // The vanishing line estimated from the ellipse pencil alone (no pose): exact in theory, but
    // it extrapolates the ellipse centres and so amplifies their noise.
    let e1 = errors(opts);
    table("refined (pencil)", &e1);
    assert!(rms(&e1) <= 0.015, "pencil RMS {}", rms(&e1));
    // Without the correction (the weighted mean of the ellipse centres), for the record.
    let e0 = errors(RingOptions {
        perspective_correction: false,
        ..opts
    });
    table("refined (no persp.)", &e0);
    // The dual-conic ring estimator.
    let e2 = errors_with_line(
        RingOptions {
            ring_fit: shaketrack::track::rings::RingFit::DualConic,
            ..opts
        },
        Some(vanishing_line(0)),
    );
    table("refined dual conic", &e2);
    assert!(rms(&e2) <= 0.012, "dual-conic RMS {}", rms(&e2));
}

#[test]
fn article_hough_method_is_sub_pixel() {
    let e = errors(RingOptions {
        method: Method::Article,
        ..Default::default()
    });
    table("article (Hough)", &e);
    let r = rms(&e);
    // Anchor: OpenCV HoughCircles 0.40 px RMS on these frames.
    assert!(r < 0.5, "article RMS {r} px");
}
