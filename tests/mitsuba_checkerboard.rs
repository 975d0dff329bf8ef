//! The checkerboard detectors and trackers against the exact truth of the independent Mitsuba 3
//! frames (`../shared/fixtures/mitsuba-roof-7/`): per pattern kind and method, the RMS error of
//! the corners and centres detected in frame 0 and of the centres tracked over frames 1-6.
//! Run with `cargo test --release --test mitsuba_checkerboard -- --nocapture` for the table.

#[path = "checker_support/mod.rs"]
mod common;
#[path = "render_support/mod.rs"]
mod render_common;

use std::collections::BTreeMap;
use std::sync::Arc;

use common::mitsuba::{Fixture, click_offset, fixture, nearest_errors, rms};
use shaketrack::geometry::Point2;
use shaketrack::imgproc::FrameView;
use shaketrack::render::{Frame, RenderOptions, Renderer};
use shaketrack::track::Method;
use shaketrack::track::checkerboard::{
    CheckerboardOptions, CheckerboardTracker, HarrisStyle, SubpixelSurface,
};

/// Errors of one configuration, pooled per pattern kind.
#[derive(Default, Debug)]
struct Pool {
    corners0: Vec<f64>,
    centre0: Vec<f64>,
    centre_track: Vec<f64>,
    displacement: Vec<f64>,
    /// Displacement errors in frames 1-3 (inter-frame motion under 2.6 px).
    displacement_early: Vec<f64>,
    lost: usize,
    failed_init: usize,
}

/// Runs every checkerboard target through `options`; `n_of` picks N from the tiles per side.
fn run(
    fx: &Fixture,
    options: &CheckerboardOptions,
    n_of: impl Fn(usize) -> usize,
) -> BTreeMap<String, Pool> {
    let frames: Vec<&dyn FrameView> = fx.frames.iter().map(|f| f as &dyn FrameView).collect();
    run_on(fx, &frames, options, n_of)
}

/// [`run`] on other frames of the same scene (the fixture's truth).
fn run_on(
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

fn print(name: &str, pools: &BTreeMap<String, Pool>) {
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

fn interior(tiles: usize) -> usize {
    (tiles - 1) * (tiles - 1)
}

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

/// The article's method with the other readings of its text (run with `--ignored`).
#[test]
#[ignore]
fn article_method_variants_on_mitsuba_frames() {
    let fx = fixture();
    let o = CheckerboardOptions::default();
    let pools_r = run(
        fx,
        &CheckerboardOptions {
            subpixel: SubpixelSurface::Response,
            ..o.clone()
        },
        interior,
    );
    print(
        "article (Eq. 3 on the Harris response), N = interior corners",
        &pools_r,
    );
    let pools9 = run(fx, &o, |t| if t == 2 { 9 } else { interior(t) });
    print(
        "article, 2-tile boards with N = 9 (outer corners and edge midpoints too)",
        &pools9,
    );
    let opencv_style = CheckerboardOptions {
        harris_style: HarrisStyle::OpenCv,
        ..o.clone()
    };
    print(
        "article with OpenCV's Harris (Sobel, box window)",
        &run(fx, &opencv_style, interior),
    );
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

/// The fixture's seven frames drawn by our renderer with `options` (lazily: only the tiles the
/// trackers read are rendered).
fn roof7_frames(options: &RenderOptions) -> Vec<Frame> {
    let (json, scene) = render_common::roof7_scene();
    (0..fixture().frames.len())
        .map(|fi| {
            let motion = render_common::roof7_motion(&json, fi);
            let r = Renderer::new(scene.clone(), motion, *options).unwrap();
            Frame::new(Arc::new(r), fi as u64)
        })
        .collect()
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

/// Diagnostic (`--ignored`): the line fit.
#[test]
#[ignore]
fn line_fit_refined() {
    let fx = fixture();
    let box_only = roof7_frames(&RenderOptions::ideal());
    let mut po = RenderOptions::ideal();
    po.psf.enabled = true;
    po.psf.supersampling = 3;
    let blurred = roof7_frames(&po);
    let sets: [(&str, Vec<&dyn FrameView>); 3] = [
        (
            "Mitsuba",
            fx.frames.iter().map(|f| f as &dyn FrameView).collect(),
        ),
        (
            "ours box-only",
            box_only.iter().map(|f| f as &dyn FrameView).collect(),
        ),
        (
            "ours PSF",
            blurred.iter().map(|f| f as &dyn FrameView).collect(),
        ),
    ];
    for (name, frames) in &sets {
        for max in [None, Some(0.35), Some(f64::INFINITY)] {
            let o = CheckerboardOptions {
                method: Method::Refined,
                line_fit_max_sigma_px: max,
                ..Default::default()
            };
            print(
                &format!("{name}, line fit below {max:?}"),
                &run_on(fx, frames, &o, interior),
            );
        }
    }
}

/// Diagnostic (`--ignored`): the refined method's error against its smoothing and symmetry
/// radius.
#[test]
#[ignore]
fn sweep_refined() {
    let fx = fixture();
    for sigma in [0.0, 0.5, 0.7, 1.0, 1.4] {
        for rad in [0.6, 0.8, 0.95] {
            let o = CheckerboardOptions {
                method: Method::Refined,
                symmetry_sigma: sigma,
                symmetry_radius_tiles: rad,
                ..Default::default()
            };
            let pools = run(fx, &o, interior);
            let all: Vec<f64> = pools
                .values()
                .flat_map(|p| p.centre_track.clone())
                .collect();
            let c2: Vec<f64> = pools
                .iter()
                .filter(|(k, _)| k.starts_with("cb2"))
                .flat_map(|(_, p)| p.centre_track.clone())
                .collect();
            let c45: Vec<f64> = pools
                .iter()
                .filter(|(k, _)| !k.starts_with("cb2"))
                .flat_map(|(_, p)| p.centre_track.clone())
                .collect();
            let fails: usize = pools.values().map(|p| p.failed_init + p.lost).sum();
            println!(
                "sigma {sigma} rad {rad}: all {:.4} cb2 {:.4} cb4/5 {:.4} fails {fails}",
                rms(&all),
                rms(&c2),
                rms(&c45)
            );
        }
    }
}

/// Diagnostic (`--ignored`): signed centre errors per target and frame, and their mean (a
/// convention error would show as a common bias).
#[test]
#[ignore]
fn bias_refined() {
    let fx = fixture();
    let o = CheckerboardOptions {
        method: Method::Refined,
        symmetry_sigma: 1.0,
        ..Default::default()
    };
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for (i, t) in fx.targets.iter().enumerate() {
        let (ox, oy) = click_offset(i);
        let mut tr = CheckerboardTracker::init(
            &fx.frames[0],
            Point2::new(t.centre[0].x + ox, t.centre[0].y + oy),
            interior(t.tiles),
            o.clone(),
        )
        .unwrap();
        let mut line = format!("{} {:<10}", t.id, t.kind);
        let e = tr.reference().centre - t.centre[0];
        line += &format!(" ({:+.3},{:+.3})", e.x, e.y);
        for k in 1..7 {
            let r = tr.track(&fx.frames[k]);
            let e = r.centre - t.centre[k];
            sx += e.x;
            sy += e.y;
            n += 1.0;
            line += &format!(" ({:+.3},{:+.3})", e.x, e.y);
        }
        println!("{line}");
    }
    println!("mean error ({:.4}, {:.4})", sx / n, sy / n);
}
