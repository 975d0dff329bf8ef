//! The checkerboard detectors and trackers against the exact truth of the independent Mitsuba 3
//! frames (`tests/fixtures/mitsuba-roof-7/`): per pattern kind and method, the RMS error of
//! the corners and centres detected in frame 0 and of the centres tracked over frames 1-6.
//! Run with `cargo test --release --test mitsuba_checkerboard -- --nocapture` for the table; the
//! other readings of the article's method and the refined method's sweeps are the example
//! `mitsuba_checkerboard_diagnostics`.

#[path = "checker_support/mod.rs"]
mod common;
#[path = "render_support/mod.rs"]
mod render_common;

use std::collections::BTreeMap;

use common::boards::{Pool, interior, print, run, run_on};
use common::mitsuba::{fixture, rms};
use render_common::roof7_frames;
use shaketrack::imgproc::FrameView;
use shaketrack::render::RenderOptions;
use shaketrack::track::Method;
use shaketrack::track::checkerboard::CheckerboardOptions;

#[test]
fn article_method_on_mitsuba_frames() {
    let fx = fixture();
    let o = CheckerboardOptions::default();
    let pools = run(fx, &o, interior);
    print("article (Eq. 3 on intensity), N = interior corners", &pools);
    for (k, p) in &pools {
        assert_eq!(p.failed_init, 0, "{k}");
        // Pixel-level Harris plus one quadratic step: within two pixels (measured 0.2-1.0).
        assert!(rms(&p.centre0) < 2.0, "{k}: {}", rms(&p.centre0));
        // Frame-to-frame KLT: a few hundredths of a pixel in displacement for most targets
        // (OpenCV's LK measured 0.026-0.037 px on these frames). The article's corners include
        // whatever Harris ranks highest, outline corners too, and one sliding along an edge
        // moves the mean of a board by tenths of a pixel: the median per kind is asserted.
        let mut d = p.displacement_early.clone();
        d.sort_by(f64::total_cmp);
        let median = d[d.len() / 2];
        assert!(median < 0.1, "{k}: median {median}");
    }
}

#[test]
fn refined_method_on_mitsuba_frames() {
    let fx = fixture();
    let o = CheckerboardOptions {
        method: Method::Refined,
        ..Default::default()
    };
    let pools = run(fx, &o, interior);
    print(
        "refined (symmetry corners, lattice homography, per-frame measurement)",
        &pools,
    );
    for (k, p) in &pools {
        assert_eq!(p.failed_init, 0, "{k}");
        assert_eq!(p.lost, 0, "{k}");
    }
    let all: Vec<f64> = pools
        .values()
        .flat_map(|p| p.centre_track.clone())
        .collect();
    println!(
        "refined centres, all targets, frames 1-6: {:.4} px RMS",
        rms(&all)
    );
    let article = run(fx, &CheckerboardOptions::default(), interior);
    for (k, p) in &pools {
        // Measured 0.0031-0.0129 px (frame 0) and 0.0036-0.0155 px (frames 1-6) per kind: the
        // boards are measured from their lattice lines (these frames' edges are sharp), except
        // the 10 cm single-corner board, whose 5.5 px tiles leave its lines too few clear
        // pixels (symmetry centre, 0.0155 px).
        assert!(rms(&p.centre0) < 0.02, "{k}: {}", rms(&p.centre0));
        assert!(rms(&p.centre_track) < 0.02, "{k}: {}", rms(&p.centre_track));
        assert!(rms(&p.centre_track) < rms(&article[k].centre_track), "{k}");
    }
    // The goal: refined centres within 0.01 px RMS (measured 0.0069 px; by symmetry
    // centres alone 0.0185 px, see `refined_boards_on_our_render_of_the_mitsuba_scene`).
    assert!(rms(&all) < 0.01, "{}", rms(&all));
    let displacement: Vec<f64> = pools
        .values()
        .flat_map(|p| p.displacement.clone())
        .collect();
    assert!(rms(&displacement) < 0.012, "{}", rms(&displacement));
}

/// Why symmetry centres alone miss 0.01 px on the Mitsuba frames, and what the line fit does:
/// the same scene drawn by our renderer, noise-free (exact pixel areas, 8-bit sRGB, no noise),
/// gives the same symmetry errors target by target, so neither the reference's Monte-Carlo
/// noise nor the truth is the cause; with the optics' blur before sampling (our default PSF,
/// sigma 0.52 px), the same boards are measured within 0.01 px. The fixture's box-filtered frames
/// have sharp one-pixel edges, whose aliasing the symmetry fit's interpolation cannot undo (worst
/// at 3-15 deg, where the pixel phase along an edge changes too slowly to average out over a
/// corner's window). The default refined method sees the sharp edges in the reference frame
/// (fitted blur under 0.35 px) and measures those boards from their lattice lines, with a model
/// of the pixel integral; on the blurred frames it keeps the symmetry centres.
#[test]
fn refined_boards_on_our_render_of_the_mitsuba_scene() {
    let fx = fixture();
    let symmetry = CheckerboardOptions {
        method: Method::Refined,
        line_fit_max_sigma_px: None,
        ..Default::default()
    };
    let default = CheckerboardOptions {
        method: Method::Refined,
        ..Default::default()
    };
    let per_kind = |pools: &BTreeMap<String, Pool>| -> Vec<f64> {
        pools.values().map(|p| rms(&p.centre_track)).collect()
    };
    let all = |pools: &BTreeMap<String, Pool>| -> f64 {
        rms(&pools
            .values()
            .flat_map(|p| p.centre_track.clone())
            .collect::<Vec<_>>())
    };
    let ideal = roof7_frames(&RenderOptions::ideal());
    let box_views: Vec<&dyn FrameView> = ideal.iter().map(|f| f as &dyn FrameView).collect();
    let mut blurred_options = RenderOptions::ideal();
    blurred_options.psf.enabled = true;
    blurred_options.psf.supersampling = 3;
    let blurred = roof7_frames(&blurred_options);
    let psf_views: Vec<&dyn FrameView> = blurred.iter().map(|f| f as &dyn FrameView).collect();
    let mut results = Vec::new();
    for (name, o) in [("symmetry centres", &symmetry), ("default", &default)] {
        let m = run(fx, o, interior);
        let b = run_on(fx, &box_views, o, interior);
        let p = run_on(fx, &psf_views, o, interior);
        print(&format!("refined ({name}), Mitsuba frames"), &m);
        print(&format!("refined ({name}), ours, box filter only"), &b);
        print(&format!("refined ({name}), ours, the optics' PSF"), &p);
        for pools in [&b, &p] {
            for (k, pl) in pools {
                assert_eq!(pl.failed_init + pl.lost, 0, "{name} {k}");
            }
        }
        println!(
            "{name}: centres, frames 1-6: Mitsuba {:.4}, ours box-only {:.4}, ours with PSF {:.4} px",
            all(&m),
            all(&b),
            all(&p)
        );
        results.push((m, b, p));
    }
    let (sm, sb, sp) = &results[0];
    let (m, b, p) = (all(sm), all(sb), all(sp));
    // Measured: Mitsuba 0.0185, ours box-only 0.0173, ours with the PSF 0.0052 px.
    assert!(
        (b / m - 1.0).abs() < 0.2,
        "box-only {b} against Mitsuba {m}"
    );
    assert!(p < 0.01, "with the PSF {p}");
    assert!(
        p < 0.5 * b,
        "the PSF should remove most of the error: {p} against {b}"
    );
    // Per kind, the noise-free box-filtered frames reproduce the reference's errors.
    let (x, y) = (per_kind(sm), per_kind(sb));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (mx, my) = (mean(&x), mean(&y));
    let cov: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    let r = cov / (vx * vy).sqrt();
    println!("per-kind correlation of the two box-filtered sets (symmetry): {r:.3}");
    assert!(r > 0.8, "correlation {r}");
    // The default: lines on the sharp frames (measured Mitsuba 0.0069, ours 0.0038 px), the
    // symmetry centres unchanged on the blurred ones.
    let (dm, db, dp) = &results[1];
    assert!(all(dm) < 0.01, "default on Mitsuba {}", all(dm));
    assert!(all(db) < 0.005, "default on ours box-only {}", all(db));
    assert_eq!(all(dp), p, "the blurred frames keep the symmetry centres");
}
