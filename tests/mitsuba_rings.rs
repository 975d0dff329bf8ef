//! Ring-target centres on the independent Mitsuba 3 frames (`../shared/fixtures/mitsuba-roof-7`),
//! against the exact projected centres of the fixture, for both methods.

mod common;

use common::{RING_TARGETS, coarse_click, frames, ring_radii_px, truth_centre};
use shaketrack::track::Method;
use shaketrack::track::rings::{RingOptions, RingTracker};

/// Per target, per frame, the centre error `[dx, dy]` of `method` tracking frames 0..6 in order.
fn errors(options: RingOptions) -> Vec<Vec<[f64; 2]>> {
    let fr = frames();
    RING_TARGETS
        .iter()
        .map(|id| {
            let mut t = RingTracker::init(&fr[0], coarse_click(id), &ring_radii_px(id), options)
                .unwrap_or_else(|e| panic!("{id}: {e}"));
            let mut out = Vec::new();
            let c = t.reference().centre;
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
    let all: Vec<f64> = e.iter().flatten().map(|d| d[0] * d[0] + d[1] * d[1]).collect();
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
fn refined_ring_centres_are_within_a_hundredth_of_a_pixel() {
    let e = errors(RingOptions {
        method: Method::Refined,
        ..Default::default()
    });
    table("refined", &e);
    let r = rms(&e);
    assert!(r <= 0.01, "refined RMS {r} px");
    // Without the perspective correction (the plain ellipse-centre mean), for the record.
    let e0 = errors(RingOptions {
        method: Method::Refined,
        perspective_correction: false,
        ..Default::default()
    });
    table("refined, no persp.", &e0);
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
