//! Faults the trackers must survive, on noise-free frames drawn in the test (code independent of
//! the crate's renderer): small boards at many sub-pixel phases and yaws, a black frame, a brief
//! occlusion.

use shaketrack::geometry::Point2;
use shaketrack::imgproc::ImageF32;
use shaketrack::track::checkerboard::{CheckerboardOptions, CheckerboardTracker};
use shaketrack::track::rings::{RingOptions, RingTracker};
use shaketrack::track::{LostReason, Method, TrackStatus};

/// Linear albedos of the Mitsuba fixture's materials (grey; the red of a red/white board as the
/// luma of its sRGB encoding, decoded again).
const WHITE: f64 = 0.8;
const BLACK: f64 = 0.039;
const ROOF: f64 = 0.35;

fn srgb(l: f64) -> f64 {
    let l = l.clamp(0.0, 1.0);
    if l <= 0.0031308 {
        12.92 * l
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    }
}

/// A board of `tiles × tiles` squares of `tile` px, centred at `c`, turned by `yaw` degrees, on a
/// uniform background: each pixel the mean linear radiance over `s × s` sample points of its
/// square, sRGB-encoded and rounded to 8 bits (no noise: flat regions are exactly flat).
#[derive(Clone, Copy)]
struct Board {
    c: (f64, f64),
    tile: f64,
    tiles: usize,
    yaw_deg: f64,
    dark: f64,
    light: f64,
    background: f64,
}

impl Board {
    fn new(c: (f64, f64), tile: f64, tiles: usize, yaw_deg: f64) -> Board {
        Board {
            c,
            tile,
            tiles,
            yaw_deg,
            dark: BLACK,
            light: WHITE,
            background: ROOF,
        }
    }

    fn radiance(&self, x: f64, y: f64) -> f64 {
        let (s, co) = self.yaw_deg.to_radians().sin_cos();
        let (dx, dy) = (x - self.c.0, y - self.c.1);
        let (u, v) = (co * dx + s * dy, -s * dx + co * dy);
        let half = self.tile * self.tiles as f64 / 2.0;
        if u.abs() >= half || v.abs() >= half {
            return self.background;
        }
        let i = ((u + half) / self.tile).floor() as usize;
        let j = ((v + half) / self.tile).floor() as usize;
        if (i + j) % 2 == 0 {
            self.dark
        } else {
            self.light
        }
    }
}

/// Concentric circles of radii `r`, `2r/3`, `r/3` about `c`, black, white and black inside
/// each, on a uniform background.
#[derive(Clone, Copy)]
struct Rings {
    c: (f64, f64),
    r: f64,
}

impl Rings {
    fn radii(&self) -> [f64; 3] {
        [self.r, self.r * 2.0 / 3.0, self.r / 3.0]
    }
}

/// A target drawn into a frame.
trait Target {
    /// Linear radiance at a point.
    fn radiance(&self, x: f64, y: f64) -> f64;
    /// Half the side of a square about the centre outside which it is background.
    fn reach(&self) -> f64;
    fn centre(&self) -> (f64, f64);
}

impl Target for Board {
    fn radiance(&self, x: f64, y: f64) -> f64 {
        Board::radiance(self, x, y)
    }
    fn reach(&self) -> f64 {
        self.tile * self.tiles as f64 * 0.75 + 2.0
    }
    fn centre(&self) -> (f64, f64) {
        self.c
    }
}

impl Target for Rings {
    fn radiance(&self, x: f64, y: f64) -> f64 {
        let d = (x - self.c.0).hypot(y - self.c.1);
        let [a, b, c] = self.radii();
        if d < c {
            BLACK
        } else if d < b {
            WHITE
        } else if d < a {
            BLACK
        } else {
            ROOF
        }
    }
    fn reach(&self) -> f64 {
        self.r + 2.0
    }
    fn centre(&self) -> (f64, f64) {
        self.c
    }
}

/// The frame of `targets` on `background`: each pixel the mean linear radiance over 12 x 12
/// sample points of its square, sRGB-encoded and rounded to 8 bits.
fn draw_targets(w: usize, h: usize, targets: &[&dyn Target], background: f64) -> ImageF32 {
    const S: usize = 12;
    let flat = ((srgb(background) * 255.0).round() / 255.0) as f32;
    ImageF32::from_fn(w, h, |x, y| {
        let t = targets.iter().find(|t| {
            let (c, r) = (t.centre(), t.reach());
            (x as f64 - c.0).abs() < r && (y as f64 - c.1).abs() < r
        });
        let Some(t) = t else {
            return flat;
        };
        let mut sum = 0.0;
        for j in 0..S {
            for i in 0..S {
                let px = x as f64 - 0.5 + (i as f64 + 0.5) / S as f64;
                let py = y as f64 - 0.5 + (j as f64 + 0.5) / S as f64;
                sum += t.radiance(px, py);
            }
        }
        ((srgb(sum / (S * S) as f64) * 255.0).round() / 255.0) as f32
    })
}

/// The frame of one board (on its own background).
fn draw(w: usize, h: usize, boards: &[Board]) -> ImageF32 {
    let t: Vec<&dyn Target> = boards.iter().map(|b| b as &dyn Target).collect();
    draw_targets(w, h, &t, boards[0].background)
}

/// A fixed pseudo-random sequence in [0, 1).
fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64) / ((1u64 << 53) as f64)
    }
}

fn options(method: Method) -> CheckerboardOptions {
    CheckerboardOptions {
        method,
        ..Default::default()
    }
}

/// The article's detector on noise-free 2 x 2 boards of 12-24 px (N = 9: the junction, the
/// outline's corners and its T-junctions) at every yaw and many sub-pixel phases. Otsu puts the
/// background with one tile colour, so the refined ROI of step 3 leaves out two of the outline
/// corners and a noise-free frame has only 7 corners in it; the detector stopped with "7 corners
/// found, 9 required" (64 of these 180 boards), while on a noisy frame noise maxima filled the
/// nine. It now keeps the corners there are (MATLAB's `MinQuality`, as on a noisy frame) and
/// the centre is the mean of those.
#[test]
fn article_detects_noise_free_2x2_boards_at_every_yaw_and_phase() {
    let mut worst = 0.0f64;
    for tile in [6.0, 7.5, 9.0, 10.5, 12.0] {
        for yaw in [0.0, 3.0, 7.0, 15.0, 30.0, 45.0] {
            for ph in 0..6 {
                let c = (60.0 + ph as f64 * 0.17, 60.0 + ph as f64 * 0.29);
                let f = draw(120, 120, &[Board::new(c, tile, 2, yaw)]);
                let tr = CheckerboardTracker::init(
                    &f,
                    Point2::new(61.0, 59.0),
                    9,
                    options(Method::Article),
                )
                .unwrap_or_else(|e| panic!("tile {tile} yaw {yaw} phase {ph}: {e}"));
                let d = tr.reference();
                assert!(
                    d.corners.len() >= 7,
                    "tile {tile} yaw {yaw}: {:?}",
                    d.corners
                );
                let e = (d.centre.x - c.0).hypot(d.centre.y - c.1);
                worst = worst.max(e);
                // Pixel-level Harris plus the quadratic step (on the Mitsuba frames 0.8-0.9 px
                // RMS for these boards).
                assert!(
                    e < 0.2 * tile,
                    "tile {tile} yaw {yaw} phase {ph}: {e:.3} px off"
                );
            }
        }
    }
    println!("worst centre error {worst:.3} px");
}

/// The refined tracker on noise-free 5 x 5 boards of 19-23 px (tiles of 3.8-4.6 px) jumping up
/// to 3 px per axis between frames, at yaws 0-45° on two backgrounds and with a grey dark tile.
/// The template search's coarse level (2 x 2 means: tiles of 2 px, aliased) ranked a shift by
/// whole tiles first, which the full-resolution descent then refined to a wrong minimum: the
/// symmetry fits then failed ("lattice fit residual NaN") or the template residual was too
/// large, and the board was lost (6 of 63 boards) for the rest of the sequence. The descent
/// now also starts from the predicted shift and from a second coarse basin.
#[test]
fn refined_tracks_noise_free_5x5_boards_through_jumps() {
    let mut rnd = lcg(12345);
    let (mut lost, mut frames, mut worst) = (0usize, 0usize, 0.0f64);
    for tile in [3.8, 4.2, 4.6] {
        for yaw in [0.0, 3.0, 7.0, 12.0, 20.0, 30.0, 45.0] {
            for (dark, bg) in [(BLACK, ROOF), (BLACK, 0.18), (0.12, ROOF)] {
                let mk = |c: (f64, f64)| {
                    let mut b = Board::new(c, tile, 5, yaw);
                    b.dark = dark;
                    b.background = bg;
                    draw(140, 140, &[b])
                };
                let c0 = (70.3, 69.6);
                // One of these boards (the 4.2 px tiles at 45° on the darker ground) is not
                // found in the reference frame (too few junctions in the ROI's cells).
                let Ok(mut tr) = CheckerboardTracker::init(
                    &mk(c0),
                    Point2::new(71.0, 69.0),
                    16,
                    options(Method::Refined),
                ) else {
                    assert!(
                        tile == 4.2 && yaw == 45.0,
                        "tile {tile} yaw {yaw} not detected"
                    );
                    continue;
                };
                let det = tr.reference().centre;
                let mut c = c0;
                for k in 1..25 {
                    c = (c.0 + 6.0 * (rnd() - 0.5), c.1 + 6.0 * (rnd() - 0.5));
                    c = (c.0.clamp(55.0, 85.0), c.1.clamp(55.0, 85.0));
                    frames += 1;
                    let r = tr.track(&mk(c));
                    if !r.status.is_tracked() {
                        lost += 1;
                        continue;
                    }
                    let e = (r.centre.x - det.x - (c.0 - c0.0))
                        .hypot(r.centre.y - det.y - (c.1 - c0.1));
                    worst = worst.max(e);
                    assert!(e < 0.05, "tile {tile} yaw {yaw} frame {k}: {e:.4} px");
                }
            }
        }
    }
    println!("{lost} of {frames} frames lost; worst displacement error {worst:.4} px");
    assert!(lost <= 2, "{lost} of {frames} frames lost");
}

/// What a sequence of reports says of a target: per frame, tracked (`T`), re-acquired (`R`) or
/// lost (`L`).
fn letters(statuses: &[TrackStatus]) -> String {
    statuses
        .iter()
        .map(|s| match s {
            TrackStatus::Tracked => 'T',
            TrackStatus::Reacquired { .. } => 'R',
            TrackStatus::Lost { .. } => 'L',
        })
        .collect()
}

/// A drifting scene (0.37, -0.21 px per frame) with a black frame 5 and, separately, frames 4-6
/// hidden under a uniform bright patch (a passing object): every board (2 x 2, 4 x 4, 5 x 5,
/// both methods) and the ring target (both methods) is lost in the faulty frames and re-acquired
/// in the first good one after them, then tracked, at its true displacement. They stayed lost to
/// the end before.
#[test]
fn targets_are_reacquired_after_a_black_frame_and_an_occlusion() {
    let step = (0.37, -0.21);
    let at = |c: (f64, f64), k: usize| (c.0 + step.0 * k as f64, c.1 + step.1 * k as f64);
    let boards = [
        (2usize, 9.0, 9usize, 7.0),
        (4, 5.5, 9, 12.0),
        (5, 4.4, 16, 3.0),
    ];
    for fault in ["black", "occluded"] {
        let faulty = |k: usize| match fault {
            "black" => k == 5,
            _ => (4..=6).contains(&k),
        };
        let frame_of = |target: &dyn Target, k: usize| -> ImageF32 {
            let mut f = draw_targets(140, 140, &[target], ROOF);
            if faulty(k) {
                let v = if fault == "black" { 0.0 } else { 0.95 };
                for y in 0..140 {
                    for x in 0..140 {
                        if fault == "black" || (40..100).contains(&x) && (40..100).contains(&y) {
                            f.set(x, y, v);
                        }
                    }
                }
            }
            f
        };
        for method in [Method::Article, Method::Refined] {
            for &(tiles, tile, n_article, yaw) in &boards {
                let c0 = (70.2, 69.7);
                let n = if method == Method::Article {
                    n_article
                } else {
                    (tiles - 1) * (tiles - 1)
                };
                let board = |k: usize| Board::new(at(c0, k), tile, tiles, yaw);
                let mut tr = CheckerboardTracker::init(
                    &frame_of(&board(0), 0),
                    Point2::new(71.0, 69.0),
                    n,
                    options(method),
                )
                .unwrap();
                let c_ref = tr.reference().centre;
                let mut statuses = Vec::new();
                for k in 1..=10 {
                    let r = tr.track(&frame_of(&board(k), k));
                    if r.status.is_tracked() {
                        let t = at(c0, k);
                        let e = (r.centre.x - c_ref.x - (t.0 - c0.0))
                            .hypot(r.centre.y - c_ref.y - (t.1 - c0.1));
                        let limit = if method == Method::Article { 0.1 } else { 0.03 };
                        assert!(
                            e < limit,
                            "{fault} {method:?} {tiles}x{tiles} frame {k}: {e}"
                        );
                    } else {
                        assert!(r.centre.x.is_nan());
                    }
                    statuses.push(r.status);
                }
                let want = if fault == "black" {
                    "TTTTLRTTTT"
                } else {
                    "TTTLLLRTTT"
                };
                assert_eq!(
                    letters(&statuses),
                    want,
                    "{fault} {method:?} {tiles}x{tiles}: {statuses:?}"
                );
                let first = if fault == "black" { 5 } else { 4 };
                assert!(
                    matches!(
                        statuses[first - 1],
                        TrackStatus::Lost {
                            reason: LostReason::LowContrast { .. },
                            ..
                        }
                    ),
                    "{fault} {method:?} {tiles}x{tiles}: {statuses:?}"
                );
                assert_eq!(
                    statuses[want.find('R').unwrap()],
                    TrackStatus::Reacquired { lost_frame: first }
                );
            }
            let rings = |k: usize| Rings {
                c: at(c0(), k),
                r: 11.0,
            };
            fn c0() -> (f64, f64) {
                (70.37, 68.81)
            }
            let o = RingOptions {
                method,
                ..RingOptions::default()
            };
            let radii = rings(0).radii();
            let mut tr = RingTracker::init(&frame_of(&rings(0), 0), [71.0, 68.0], &radii, o)
                .unwrap_or_else(|e| panic!("{method:?}: {e}"));
            let mut statuses = Vec::new();
            for k in 1..=10 {
                let r = tr.track(&frame_of(&rings(k), k));
                if r.status.is_tracked() {
                    let t = at(c0(), k);
                    let e = (r.centre[0] - t.0).hypot(r.centre[1] - t.1);
                    let limit = if method == Method::Article { 0.5 } else { 0.05 };
                    assert!(e < limit, "{fault} {method:?} rings frame {k}: {e}");
                }
                statuses.push(r.status);
            }
            let want = if fault == "black" {
                "TTTTLRTTTT"
            } else {
                "TTTLLLRTTT"
            };
            assert_eq!(
                letters(&statuses),
                want,
                "{fault} {method:?} rings: {statuses:?}"
            );
        }
    }
}

/// A target hidden for six frames while it moves 4 px a frame is 24 px from where it was last
/// seen when it comes back: beyond the refined template search (12 px) and half the article's
/// ROI (25 px, less the board). Given where its neighbours' motion puts it (what the analysis
/// passes), both methods re-acquire it in the first frame it is visible again.
#[test]
fn a_target_is_searched_for_where_it_is_predicted() {
    let step = (4.0, 0.5);
    let c0 = (60.3, 70.6);
    let at = |k: usize| (c0.0 + step.0 * k as f64, c0.1 + step.1 * k as f64);
    for method in [Method::Article, Method::Refined] {
        // A 4 x 4 board: nine interior corners for both methods.
        let n = 9;
        let frame = |k: usize, hidden: bool| {
            let mut f = draw(200, 140, &[Board::new(at(k), 5.5, 4, 9.0)]);
            if hidden {
                for v in f.data_mut() {
                    *v = 0.0;
                }
            }
            f
        };
        let mut tr = CheckerboardTracker::init(
            &frame(0, false),
            Point2::new(61.0, 70.0),
            n,
            options(method),
        )
        .unwrap();
        let c_ref = tr.reference().centre;
        assert!(tr.track(&frame(1, false)).status.is_tracked());
        for k in 2..=7 {
            assert!(!tr.track(&frame(k, true)).status.is_tracked());
        }
        let predicted = Point2::new(c_ref.x + at(8).0 - c0.0, c_ref.y + at(8).1 - c0.1);
        let r = tr.track_predicted(&frame(8, false), Some(predicted));
        assert_eq!(
            r.status,
            TrackStatus::Reacquired { lost_frame: 2 },
            "{method:?}"
        );
        let e = (r.centre.x - predicted.x).hypot(r.centre.y - predicted.y);
        assert!(e < 0.1, "{method:?}: {e}");
        assert!(r.warning.is_some_and(|w| w.contains("re-acquired")));
        let r = tr.track(&frame(9, false));
        assert_eq!(r.status, TrackStatus::Tracked, "{method:?}");
    }
}
