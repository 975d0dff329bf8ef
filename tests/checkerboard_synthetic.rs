//! Checkerboards rendered in the test by exact area integration (each pixel is the exact mean of
//! the ideal pattern over its square; code independent of the crate's renderer): the bias curve of
//! both methods over sub-pixel shifts, and lost-target handling (leaving the frame, blanked).

#[path = "checker_support/mod.rs"]
mod common;

use common::synthetic::{BACKGROUND, BLACK, WHITE, render};
use shaketrack::geometry::Point2;
use shaketrack::imgproc::ImageF32;
use shaketrack::track::checkerboard::{CheckerboardOptions, CheckerboardTracker};
use shaketrack::track::{LostReason, Method, TrackStatus};

fn options(method: Method) -> CheckerboardOptions {
    CheckerboardOptions {
        method,
        ..Default::default()
    }
}

/// Centre error of detection and of tracking for shifts δ ∈ [0, 1) along a skew direction.
fn bias_curve(method: Method, tiles: usize, tile: f64) -> (Vec<f64>, Vec<f64>) {
    let n = (tiles - 1) * (tiles - 1);
    let c0 = (60.2, 59.7);
    let shift = |d: f64| (c0.0 + d, c0.1 + 0.6 * d);
    let f0 = render(120, 120, c0, tile, tiles);
    let mut tr =
        CheckerboardTracker::init(&f0, Point2::new(61.0, 58.0), n, options(method)).unwrap();
    let (mut det, mut trk) = (Vec::new(), Vec::new());
    for s in 0..10 {
        let d = s as f64 / 10.0;
        let c = shift(d);
        let f = render(120, 120, c, tile, tiles);
        let once =
            CheckerboardTracker::init(&f, Point2::new(61.0, 58.0), n, options(method)).unwrap();
        det.push((once.reference().centre - Point2::new(c.0, c.1)).norm());
        let r = tr.track(&f);
        assert!(
            r.status.is_tracked(),
            "{method:?} shift {d}: {:?}",
            r.status
        );
        trk.push((r.centre - Point2::new(c.0, c.1)).norm());
    }
    (det, trk)
}

#[test]
fn bias_over_a_pixel_of_sub_pixel_shifts() {
    for (tiles, tile) in [(2usize, 9.0), (4, 6.0), (5, 4.5)] {
        let (ad, at) = bias_curve(Method::Article, tiles, tile);
        let (rd, rt) = bias_curve(Method::Refined, tiles, tile);
        let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
        println!(
            "{tiles} x {tiles} tiles of {tile} px: max |error| article detect {:.4} track {:.4}; refined detect {:.4} track {:.4}",
            max(&ad),
            max(&at),
            max(&rd),
            max(&rt)
        );
        println!(
            "  article detect {:?}",
            ad.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>()
        );
        println!(
            "  refined detect {:?}",
            rd.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>()
        );
        // Pixel-level Harris + one quadratic step. On a sharp X-junction the 3 x 3 Harris
        // response splits into peaks about a pixel from the junction (the gradients cancel at
        // the junction itself), so a single-corner board is off by up to ~1 px.
        assert!(max(&ad) < 1.5 && max(&at) < 1.5, "{ad:?} {at:?}");
        // Point symmetry is exact for the area-integrated board; what is left comes from
        // interpolating the sampled image at c ± d, whose phases mirror each other (measured:
        // up to 0.017 px with σ = 1 smoothing, falling with σ). Tracking is measurement in every
        // frame: no drift beyond the detection bias.
        assert!(max(&rd) < 0.025 && max(&rt) < 0.025, "{rd:?} {rt:?}");
    }
}

#[test]
fn a_target_leaving_the_frame_is_lost_with_nan() {
    for method in [Method::Article, Method::Refined] {
        let f0 = render(160, 120, (80.0, 60.0), 6.0, 4);
        let mut tr =
            CheckerboardTracker::init(&f0, Point2::new(80.0, 60.0), 9, options(method)).unwrap();
        let mut lost_at = None;
        for k in 1..=30 {
            let f = render(160, 120, (80.0 + 3.0 * k as f64, 60.0), 6.0, 4);
            let r = tr.track(&f);
            match (&r.status, lost_at) {
                (TrackStatus::Tracked, None) => {
                    assert!(r.centre.x.is_finite());
                    assert!(
                        (r.centre.x - 80.0 - 3.0 * k as f64).abs() < 1.0,
                        "{method:?} {k}: {:?}",
                        r.centre
                    );
                }
                (TrackStatus::Lost { reason, frame }, None) => {
                    assert_eq!(*reason, LostReason::OutOfFrame, "{method:?}");
                    assert_eq!(*frame, k);
                    assert!(r.warning.is_some());
                    lost_at = Some(k);
                }
                (TrackStatus::Lost { frame, .. }, Some(first)) => {
                    assert_eq!(*frame, first);
                    assert!(r.warning.is_none(), "the warning is given once");
                }
                (TrackStatus::Tracked | TrackStatus::Reacquired { .. }, _) => {
                    panic!("{method:?}: found again off the frame at {k}")
                }
            }
            if lost_at.is_some() {
                assert!(r.centre.x.is_nan() && r.centre.y.is_nan());
                assert!(r.corners.iter().all(|p| p.x.is_nan()));
            }
        }
        // Lost in the first frame whose search starts from a corner within 12 px (KLT half
        // window + 2) of the last column, 159: the previous frame's outermost interior corner
        // (centre + 1 tile) 80 + 3(k − 1) + 6 > 147 gives k = 22; a detector bias of up to a
        // pixel (the article's Harris) may make it k = 21.
        let k = lost_at.expect("lost");
        assert!((21..=22).contains(&k), "{method:?}: lost at {k}");
    }
}

#[test]
fn a_blanked_target_is_lost_for_low_contrast() {
    for method in [Method::Article, Method::Refined] {
        let f0 = render(120, 120, (60.0, 60.0), 6.0, 4);
        let mut tr =
            CheckerboardTracker::init(&f0, Point2::new(60.0, 60.0), 9, options(method)).unwrap();
        assert!(
            tr.track(&render(120, 120, (60.5, 60.2), 6.0, 4))
                .status
                .is_tracked()
        );
        let blank = ImageF32::new(120, 120, BACKGROUND as f32);
        let r = tr.track(&blank);
        match &r.status {
            TrackStatus::Lost {
                reason: LostReason::LowContrast { contrast },
                frame: 2,
            } => {
                assert!(*contrast < 1.0)
            }
            s => panic!("{method:?}: {s:?}"),
        }
        assert!(r.centre.x.is_nan() && r.warning.is_some());
        // No frozen or re-guessed value while it is blank; coming back, it is measured again.
        let r = tr.track(&blank);
        assert!(!r.status.is_tracked() && r.centre.x.is_nan() && r.warning.is_none());
        let r = tr.track(&f0);
        assert_eq!(
            r.status,
            TrackStatus::Reacquired { lost_frame: 2 },
            "{method:?}"
        );
        assert!(
            (r.centre.x - 60.0).hypot(r.centre.y - 60.0) < 1.0,
            "{method:?}"
        );
    }
}

#[test]
fn an_occluded_target_is_lost_by_the_refined_method() {
    let f0 = render(120, 120, (60.0, 60.0), 6.0, 4);
    let mut tr =
        CheckerboardTracker::init(&f0, Point2::new(60.0, 60.0), 9, options(Method::Refined))
            .unwrap();
    // Half the board hidden behind a uniform bright object.
    let mut f1 = render(120, 120, (60.0, 60.0), 6.0, 4);
    for y in 0..120 {
        for x in 60..120 {
            f1.set(x, y, 250.0);
        }
    }
    let r = tr.track(&f1);
    assert!(
        matches!(r.status, TrackStatus::Lost { frame: 1, .. }),
        "{:?}",
        r.status
    );
    assert!(r.centre.x.is_nan());
}

#[test]
fn the_first_frame_reports_why_it_cannot_start() {
    let blank = ImageF32::new(120, 120, BACKGROUND as f32);
    let e = CheckerboardTracker::init(&blank, Point2::new(60.0, 60.0), 9, options(Method::Article))
        .unwrap_err();
    assert!(e.to_string().contains("contrast"), "{e}");
    let f0 = render(120, 120, (60.0, 60.0), 6.0, 4);
    let e = CheckerboardTracker::init(&f0, Point2::new(5.0, 60.0), 9, options(Method::Article))
        .unwrap_err();
    assert!(e.to_string().contains("not inside"), "{e}");
    let e = CheckerboardTracker::init(&f0, Point2::new(60.0, 60.0), 8, options(Method::Refined))
        .unwrap_err();
    assert!(e.to_string().contains("N = 8"), "{e}");
}

/// A dark square on the grey ground and a light square on a black one (pixel areas integrated on
/// a 16 x 16 grid per pixel, plus a little fixed pseudo-random noise, as every real frame has,
/// for the article's Harris step to find candidates in) are as point-symmetric about their
/// centres as a 2 x 2 board is about its junction, but they are no board: the refined method
/// refuses them for their saddle contrast, and takes a real board of the same size at the same
/// place with the same noise.
#[test]
fn a_symmetric_blob_is_not_a_board() {
    // ±1.5 8-bit levels from a hash of the pixel (SplitMix64's finaliser).
    let noise = |x: usize, y: usize| {
        let mut z = (y * 1000 + x) as u64 ^ 0x9E37_79B9_7F4A_7C15;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 / (1u64 << 53) as f64 - 0.5) as f32 * 3.0 / 255.0
    };
    let shape = |inside: &dyn Fn(f64, f64) -> Option<f64>, ground: f64| {
        ImageF32::from_fn(120, 120, |x, y| {
            let mut v = 0.0;
            for j in 0..16 {
                for i in 0..16 {
                    let (px, py) = (
                        x as f64 - 0.5 + (i as f64 + 0.5) / 16.0,
                        y as f64 - 0.5 + (j as f64 + 0.5) / 16.0,
                    );
                    v += inside(px - 60.3, py - 59.6).unwrap_or(ground);
                }
            }
            (v / 256.0) as f32 + noise(x, y)
        })
    };
    let square =
        |colour: f64| move |dx: f64, dy: f64| (dx.abs() < 9.0 && dy.abs() < 9.0).then_some(colour);
    for (name, img) in [
        ("dark square", shape(&square(BLACK), BACKGROUND)),
        ("light square", shape(&square(WHITE), BLACK)),
    ] {
        let e =
            CheckerboardTracker::init(&img, Point2::new(60.0, 60.0), 1, options(Method::Refined))
                .map(|t| t.reference().centre)
                .unwrap_err();
        // Refused for its saddle contrast, or (the noise maxima under the detector's quality
        // threshold) for want of a candidate junction at all.
        let e = e.to_string();
        assert!(
            e.contains("saddle contrast") || e.contains("corners found"),
            "{name}: {e}"
        );
    }
    let mut board = render(120, 120, (60.3, 59.6), 9.0, 2);
    for y in 0..120 {
        for x in 0..120 {
            let v = board.get(x, y) + noise(x, y);
            board.set(x, y, v);
        }
    }
    let t = CheckerboardTracker::init(&board, Point2::new(60.0, 60.0), 1, options(Method::Refined))
        .unwrap();
    assert!((t.reference().centre - Point2::new(60.3, 59.6)).norm() < 0.01);
}

/// The article's tracker when KLT drops corners: a bright patch, fixed in the image, hides one
/// corner of a drifting board for four frames (a 7 x 7 KLT window, so the patch leaves it flat
/// and the backward track refuses the corner). Read strictly (`recover_corners = false`) the
/// centre is the mean of the surviving corners and jumps by about a tile / (N − 1); by default
/// the centre moves with the surviving corners' mean displacement (no jump), the patch's own
/// corners are not adopted, and the article's detector puts the dropped corner back once it is
/// visible again.
#[test]
fn corners_dropped_by_klt_neither_move_the_centre_nor_stay_lost() {
    let (tile, tiles) = (8.0, 4);
    let centre = |k: usize| (60.0 + 0.23 * k as f64, 60.0 - 0.17 * k as f64);
    let frame = |k: usize, patch: bool| {
        let mut f = render(120, 120, centre(k), tile, tiles);
        if patch && (5..9).contains(&k) {
            for y in 48..=58 {
                for x in 50..=60 {
                    f.set(x, y, 0.98);
                }
            }
        }
        f
    };
    // Centres, dropped corners, corners tracked at the end and corners re-detected, per run.
    let run = |recover: bool, patch: bool| {
        let mut o = CheckerboardOptions {
            recover_corners: recover,
            ..options(Method::Article)
        };
        (o.klt.window, o.klt.levels) = (7, 0);
        let mut tr =
            CheckerboardTracker::init(&frame(0, patch), Point2::new(60.0, 60.0), 9, o).unwrap();
        let (mut centres, mut dropped, mut at_end) = (Vec::new(), 0, 0);
        for k in 1..16 {
            let r = tr.track(&frame(k, patch));
            assert!(
                r.status.is_tracked(),
                "recover {recover}, frame {k}: {:?}",
                r.status
            );
            centres.push(r.centre);
            dropped += r
                .point_status
                .iter()
                .filter(|s| s.is_some_and(|s| !s.is_tracked()))
                .count();
            at_end = r.corners.iter().filter(|p| p.x.is_finite()).count();
        }
        (centres, dropped, at_end, tr.recovered_corners())
    };
    let (clean, clean_dropped, ..) = run(true, false);
    assert_eq!(clean_dropped, 0);
    let off = |c: &[Point2]| {
        c.iter()
            .zip(&clean)
            .map(|(a, b)| (*a - *b).norm())
            .fold(0.0f64, f64::max)
    };
    let (strict, dropped, at_end, recovered) = run(false, true);
    assert!(
        dropped >= 1 && at_end < 9 && recovered == 0,
        "{dropped} {at_end} {recovered}"
    );
    assert!(
        off(&strict) > 1.0,
        "the strict reading jumps: {}",
        off(&strict)
    );
    let (kept, dropped, at_end, recovered) = run(true, true);
    assert!(dropped >= 1 && at_end == 9, "{dropped} {at_end}");
    assert!(
        recovered >= 1 && recovered <= dropped,
        "{recovered} of {dropped}"
    );
    assert!(
        off(&kept) < 0.1,
        "the centre stays continuous: {}",
        off(&kept)
    );
}

/// The article's tracker reads only a window around the board (`read_margin`), which for the
/// simulator means only those pixels are rendered. It must find what KLT with the same options
/// finds on the whole frame: a 4 x 4 board of 5 px tiles moving 3.4 px between frames, tracked
/// through the window pyramid and, independently, by `track_points` on pyramids of the whole
/// 400 x 400 frame.
#[test]
fn the_article_tracker_reads_a_window_but_tracks_as_on_the_whole_frame() {
    use shaketrack::track::klt::{KltPyramid, track_points};
    let (a, b) = ((200.3, 199.6), (203.7, 197.9));
    let f0 = render(400, 400, a, 5.0, 4);
    let f1 = render(400, 400, b, 5.0, 4);
    let o = options(Method::Article);
    let mut tr = CheckerboardTracker::init(&f0, Point2::new(200.0, 200.0), 9, o.clone()).unwrap();
    let start = tr.reference().corners.clone();
    let r = tr.track(&f1);
    assert!(r.status.is_tracked(), "{:?}", r.status);
    let whole = track_points(
        &KltPyramid::new(f0, (0, 0), o.klt.levels),
        &KltPyramid::new(f1, (0, 0), o.klt.levels),
        &start,
        None,
        &o.klt,
    );
    for (i, ((q, s), p)) in whole.iter().zip(&r.corners).enumerate() {
        assert!(s.is_tracked(), "corner {i}: {s:?}");
        assert!(
            (*q - *p).norm() < 1e-3,
            "corner {i}: window {p:?}, whole frame {q:?}"
        );
    }
    let c0 = tr.reference().centre;
    let (dx, dy) = (r.centre.x - c0.x, r.centre.y - c0.y);
    assert!(
        (dx - 3.4).abs() < 0.05 && (dy + 1.7).abs() < 0.05,
        "({dx}, {dy})"
    );
}
