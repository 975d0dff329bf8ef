//! Diagnostics of the checkerboard trackers on the independent Mitsuba 3 frames
//! (`tests/fixtures/mitsuba-roof-7/`): tables that explain the figures `tests/mitsuba_checkerboard.rs`
//! asserts, and nothing to pass or fail.
//!
//! ```sh
//! cargo run --release --example mitsuba_checkerboard_diagnostics -- [variants|line-fit|sweep|bias]...
//! ```
//!
//! With no argument it runs all four (a few minutes on one core).

#[path = "../tests/checker_support/mod.rs"]
mod common;
#[path = "../tests/render_support/mod.rs"]
mod render_common;

use common::boards::{interior, print, run, run_on};
use common::mitsuba::{click_offset, fixture, rms};
use render_common::roof7_frames;
use shaketrack::geometry::Point2;
use shaketrack::imgproc::FrameView;
use shaketrack::render::RenderOptions;
use shaketrack::track::Method;
use shaketrack::track::checkerboard::{
    CheckerboardOptions, CheckerboardTracker, HarrisStyle, SubpixelSurface,
};

/// The diagnostics by name, in the order they run.
const DIAGNOSTICS: [(&str, fn()); 4] = [
    ("variants", article_method_variants_on_mitsuba_frames),
    ("line-fit", line_fit_refined),
    ("sweep", sweep_refined),
    ("bias", bias_refined),
];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    for a in &args {
        if !DIAGNOSTICS.iter().any(|(name, _)| name == a) {
            let names: Vec<&str> = DIAGNOSTICS.iter().map(|(name, _)| *name).collect();
            eprintln!("unknown diagnostic `{a}`: give any of {}", names.join(", "));
            std::process::exit(2);
        }
    }
    for (name, f) in DIAGNOSTICS {
        if args.is_empty() || args.iter().any(|a| a == name) {
            println!("\n== {name}");
            f();
        }
    }
}

/// The article's method with the other readings of its text.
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

/// The refined method's line fit, off, below 0.35 px of fitted blur (the default) and always, on
/// the Mitsuba frames and on our renders of the scene with and without the optics' PSF.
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

/// The refined method's error against its smoothing and symmetry
/// radius.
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

/// Signed centre errors per target and frame, and their mean (a
/// convention error would show as a common bias).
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
